"""scripts/branch_cell.py: a published cell continued under changed settings beside it, the cell left alone."""

import json
from pathlib import Path

import pytest

from inferact.errors import InferactError
from inferact.harness.suites import DATA_MOTIONS
from script_module import load_script

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "results" / "table1_cpu" / "armchair" / "summon_physics" / "s0"


def _script():
    return load_script("branch_cell")


def test_branch_config_applies_the_overrides_in_the_trainers_form():
    config = json.loads((CELL / "run" / "tracker" / "config.json").read_text())
    changed = _script().branch_config(config, ["env.episode_length=600"])
    assert changed["kind"] == "track" and changed["env"]["episode_length"] == 600
    assert {k: v for k, v in changed["env"].items() if k != "episode_length"} == \
        {k: v for k, v in config["env"].items() if k != "episode_length"}
    with pytest.raises(InferactError, match="unknown config key"):
        _script().branch_config(config, ["env.episode_lenght=600"])


@pytest.mark.skipif(not (DATA_MOTIONS / "armchair.npy").is_file(), reason="needs the SAMP clips in ../shared/data")
def test_a_branch_is_a_copy_of_the_restored_cell_with_its_own_config(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "armchair.npy").symlink_to(DATA_MOTIONS / "armchair.npy")
    script = _script()
    args = script.parse_args(["--motions", str(clips), "--method", "summon_physics", "--motion", "armchair", "--name",
                              "ep600", "--minutes", "1", "--root", str(tmp_path / "runs"), "--set", "env.episode_length=600"])
    branch, command = script.prepare_branch(args)
    assert branch.name == "s0.ep600" and command[command.index("--out") + 1] == str(branch)
    assert command[-4:] == ["env.num_slots=1", "env.episode_length=600", "--minutes", "1.0"]
    assert json.loads((branch / "tracker" / "config.json").read_text())["env"]["episode_length"] == 600
    assert json.loads((branch.with_name("s0") / "tracker" / "config.json").read_text())["env"]["episode_length"] == 512
    record = json.loads((CELL / "record.json").read_text())
    assert json.loads((branch / "branch.json").read_text())["from_env_steps"] == record["env_steps"]
    args.set = ["env.episode_length=700"]
    with pytest.raises(SystemExit, match="was branched with --set env.episode_length=600"):
        script.prepare_branch(args)
