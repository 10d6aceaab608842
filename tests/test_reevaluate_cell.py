"""scripts/reevaluate_cell.py: a published cell re-evaluated from its committed run on a fresh checkout."""

import json
from pathlib import Path

import pytest
from script_module import load_script

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "results" / "table1_cpu" / "armchair" / "summon_physics" / "s0"


def _script():
    return load_script("reevaluate_cell")


@pytest.mark.parametrize("argv, message", [
    ([str(CELL), "--motions", ".", "--set", "ppo.learning_rate=1e-4"], "only env.* settings change an evaluation"),
    (["results", "--motions", "."], "is not a published cell"),
    ([str(CELL), "--motions", "/nonexistent"], "no clip armchair.npy / .npz in /nonexistent"),
])
def test_bad_arguments_get_one_line_errors(argv, message):
    with pytest.raises(SystemExit) as exc:
        _script().main(argv)
    assert message in str(exc.value)


@pytest.mark.slow
def test_published_summon_physics_cell_reevaluates_to_its_record(shared_data, capsys):
    """The committed run gives the record's numbers again (16 rollouts, as published); a 1 mm penetration limit,
    which the seated thighs pass, is applied to the copy and ends those rollouts."""
    if not CELL.is_dir():
        pytest.skip("the armchair SUMMON in physics cell is not published in this checkout")
    script = _script()
    assert script.main([str(CELL), "--motions", str(shared_data / "motions")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reevaluated"] == out["published"]
    assert script.main([str(CELL), "--motions", str(shared_data / "motions"), "--rollouts", "2",
                        "--set", "env.max_penetration=0.001"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reevaluated"]["tracking_score"] < 0.5 * out["published"]["tracking_score"]
    assert json.loads((CELL / "record.json").read_text())["tracking_score"] == out["published"]["tracking_score"]
