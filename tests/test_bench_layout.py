"""The layout-run vs tracker throughput bench (issue 31's budget): rates from the runs' own train records, the
compile-holding first record left out, and the layout hook timed part by part."""

import json

import pytest

from inferact.harness.bench_layout import hook_breakdown, train_rate


def _write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_rate_leaves_out_the_first_train_record_and_other_kinds(tmp_path):
    rows = [{"kind": "warm_start", "env_steps": 0},
            {"kind": "train", "env_steps": 1000, "train_seconds": 60.0},  # compile inside: not timed
            {"kind": "window", "env_steps": 1500, "train_seconds": 61.0},
            {"kind": "train", "env_steps": 2000, "train_seconds": 62.0},
            {"kind": "train", "env_steps": 5000, "train_seconds": 64.0}]
    rows = [{**r, "iteration": r["env_steps"] // 1000} for r in rows]
    rate = train_rate(_write(tmp_path / "metrics.jsonl", rows))
    assert rate == {"samples_per_s": 3000 / 2.0, "timed_env_steps": 3000, "timed_seconds": 2.0, "timed_iterations": [2, 5]}
    with pytest.raises(RuntimeError, match="at or after iteration 3"):
        train_rate(tmp_path / "metrics.jsonl", start_iteration=3)  # one record left: nothing to time


def test_too_few_records_is_an_error_naming_the_option(tmp_path):
    rows = [{"kind": "train", "env_steps": 1000, "train_seconds": 60.0, "iteration": 1},
            {"kind": "train", "env_steps": 2000, "train_seconds": 61.0, "iteration": 2}]
    with pytest.raises(RuntimeError, match="--layout-iterations"):
        train_rate(_write(tmp_path / "metrics.jsonl", rows))


def test_hook_breakdown_counts_the_timed_calls_and_keeps_the_first():
    calls = {"start_window": [[0, 5.0], [4, 0.2], [8, 0.3]], "frame_value": [[2, 3.0]]}
    out = hook_breakdown(calls, first=2, last=8)
    assert out["start_window"] == {"calls": 2, "seconds": 0.5, "per_call_s": 0.25, "first_call_s": 5.0}
    assert out["frame_value"] == {"calls": 0, "seconds": 0.0, "per_call_s": None, "first_call_s": 3.0}


@pytest.mark.slow
def test_side_by_side_bench_trains_both_and_times_the_layout_hook():
    from inferact.harness.bench_layout import bench_layout_vs_tracker

    side = bench_layout_vs_tracker("proc:sit:0.45", "smoke", "native")
    assert side["tracker"]["samples_per_s"] > 0 and side["layout"]["samples_per_s"] > 0
    assert side["layout_over_tracker"] == pytest.approx(side["layout"]["samples_per_s"] / side["tracker"]["samples_per_s"])
    hook = side["layout"]["hook"]
    assert {"absorb", "start_window", "finish_window", "frame_value"} <= set(hook) and "curve" not in hook
    assert hook["start_window"]["calls"] >= 1 and hook["frame_value"]["calls"] >= 1
