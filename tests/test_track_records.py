"""inferact track record: per-clip records of a tracker run appended to a results file."""

import json

import pytest

from inferact.cli import main
from inferact.errors import InferactError
from inferact.harness.track_records import append_records, run_records


def _run_folder(tmp_path, clips=("armchair",)):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"preset": "paper", "env": {"substeps": 4}}))
    (run / "meta.json").write_text(json.dumps({
        "argv": ["/x/inferact/__main__.py", "track", "train", "--motion", "a.npy"],
        "git": {"commit": "abc123", "dirty": False}, "device": "gpu:NVIDIA H200 (x1)",
        "start_time": "2026-12-15T14:00:00", "end_time": "2026-12-15T14:08:00"}))
    (run / "summary.json").write_text(json.dumps({
        "tracking_score": 0.5, "success_rate": 0.25, "env_steps": 1000, "train_minutes": 8.04,
        "clips": [{"motion": c, "layout": {"slots": []}, "success": 0.25, "tracking_score": 0.5,
                   "num_rollouts": 4, "env_steps": 1000, "train_minutes": 8.04} for c in clips]}))
    return run


def test_record_prefers_the_given_evaluation_and_appends(tmp_path):
    run = _run_folder(tmp_path)
    ev = {"tracking_score": 0.7, "success_rate": 0.75,
          "clips": [{"motion": "armchair", "tracking_score": 0.7, "success_rate": 0.75, "scores": [0.7] * 16}]}
    (rec,) = run_records(run, ev)
    assert (rec["success"], rec["tracking_score"], rec["eval_rollouts"]) == (0.75, 0.7, 16)
    assert rec["backend"] == "mjx" and rec["device"] == "gpu:NVIDIA H200 (x1)" and rec["commit"] == "abc123"
    assert rec["command"] == "inferact track train --motion a.npy" and rec["date"] == "2026-12-15T14:08:00"
    (own,) = run_records(run)  # without an evaluation: the run's final one
    assert (own["success"], own["eval_rollouts"]) == (0.25, 4)
    results = tmp_path / "results" / "summary.json"
    assert append_records(results, [rec]) == 1
    assert append_records(results, [own]) == 2
    assert [r["success"] for r in json.loads(results.read_text())["records"]] == [0.75, 0.25]


def test_record_bad_inputs_are_one_line_errors(tmp_path, capsys):
    run = _run_folder(tmp_path)
    with pytest.raises(InferactError, match="no clip 'armchair'"):
        run_records(run, {"clips": [{"motion": "walk", "tracking_score": 0, "success_rate": 0, "scores": []}]})
    with pytest.raises(InferactError, match="config.json is missing"):
        run_records(tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text('{"rows": []}')
    with pytest.raises(InferactError, match="no 'records' list"):
        append_records(bad, [])
    assert main(["track", "record", str(run), "--eval", str(tmp_path / "none.json"), "--results", str(bad)]) == 2
    assert capsys.readouterr().err.startswith("error: --eval")
