"""Smoke dual optimisation on CPU through the CLI: every output file, resumability, user errors."""

import csv
import json

import pytest

from inferact.cli import main
from inferact.harness.tensorboard_log import read_events
from inferact.scene.layout_io import load_layout

OUTPUTS = ("generator.json", "layout.json", "pseudo_labels.csv", "metrics.jsonl", "learning_curve.csv", "summary.json",
           "config.json", "meta.json")
ARGS = ["layout", "train", "--motion", "proc:sit:0.45", "--variant", "full", "--quiet", "--set", "eval.num_rollouts=2"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("layout_run")
    assert main(ARGS + ["--out", str(out)]) == 0
    return out


def test_smoke_run_writes_every_output(run_dir):
    for name in OUTPUTS:
        assert (run_dir / name).is_file(), name
    assert any((run_dir / "checkpoints").iterdir()) and any((run_dir / "layout_checkpoints").iterdir())
    dist = json.loads((run_dir / "generator.json").read_text())
    slot = dist["motions"][0]["slots"][0]
    probs = [o["probability"] for o in slot["objects"]]
    assert len(probs) == 32 and sum(probs) == pytest.approx(1.0, abs=1e-4)
    assert all(s > 0 for s in slot["placement_std"])
    layout = load_layout(run_dir / "layout.json")
    assert layout.slots[0].object == slot["objects"][0]["object"]
    with (run_dir / "pseudo_labels.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 318 and {"v_contact", "v_free", "label", "kinematic_label"} <= set(rows[0])
    assert all(r["label"] == str(int(float(r["v_contact"]) - float(r["v_free"]) > 0)) for r in rows)
    kinds = [json.loads(line)["kind"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert "window" in kinds and "frame_value" in kinds and "train" in kinds
    curve = (run_dir / "learning_curve.csv").read_text().splitlines()
    assert curve[0].startswith("iteration,env_steps") and len(curve) >= 2
    # TensorBoard: the same window scalars beside the CSV, plus PPO's losses and the frame value updates.
    events = read_events(run_dir / "tensorboard" / "events.out.tfevents.inferact")
    rows = list(csv.DictReader(curve))
    name = rows[0]["motion"]
    for metric in ("tracking_score", "generator_return", "top_object_prob", "top_placement_x", "top_placement_yaw"):
        assert f"window/{metric}/{name}" in events, metric
    assert [s for s, _ in events[f"window/tracking_score/{name}"]] == [int(r["env_steps"]) for r in rows]
    assert [round(v, 5) for _, v in events[f"window/tracking_score/{name}"]] == pytest.approx(
        [float(r["tracking_score"]) for r in rows], abs=1e-5)
    assert "train/loss/policy" in events and "train/samples_per_s" in events
    assert any(tag.startswith("frame_value/") for tag in events)
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in ("motion", "variant", "seed", "top_object", "top_object_prob", "support_height", "placement", "gt_placement",
                "gt_support_height", "success", "tracking_score", "train_minutes", "device", "commit"):
        assert key in summary, key
    assert summary["finished"] and summary["variant"] == "full" and 0.0 <= summary["success"] <= 1.0
    assert summary["gt_support_height"] == pytest.approx(0.45)


def test_rerun_of_a_finished_run_does_nothing(run_dir, capsys):
    assert main(ARGS + ["--out", str(run_dir)]) == 0
    assert "already finished" in capsys.readouterr().out


def test_user_errors_are_one_line(tmp_path, capsys):
    assert main(ARGS + ["--out", str(tmp_path / "a"), "--set", "prior.alfa=1"]) == 2
    assert "unknown config key 'prior.alfa'" in capsys.readouterr().err
    assert main(["layout", "eval", str(tmp_path / "missing")]) == 2
    assert "not a layout run folder" in capsys.readouterr().err
    assert main(ARGS + ["--out", str(tmp_path / "b"), "--set", "env.num_slots=0"]) == 2
    assert "num_slots" in capsys.readouterr().err
