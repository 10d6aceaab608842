"""The layout-run vs tracker throughput bench (issue 31's budget): rates from the runs' own train records, the
compile-holding first record left out, and the layout hook timed part by part."""

import json

import pytest

from inferact.harness.bench_layout import train_rate


def _write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_rate_leaves_out_the_first_train_record_and_other_kinds(tmp_path):
    rows = [{"kind": "warm_start", "env_steps": 0},
            {"kind": "train", "env_steps": 1000, "train_seconds": 60.0},  # compile inside: not timed
            {"kind": "window", "env_steps": 1500, "train_seconds": 61.0},
            {"kind": "train", "env_steps": 2000, "train_seconds": 62.0},
            {"kind": "train", "env_steps": 5000, "train_seconds": 64.0}]
    rate = train_rate(_write(tmp_path / "metrics.jsonl", rows))
    assert rate == {"samples_per_s": 3000 / 2.0, "timed_env_steps": 3000, "timed_seconds": 2.0}


def test_too_few_records_is_an_error_naming_the_option(tmp_path):
    rows = [{"kind": "train", "env_steps": 1000, "train_seconds": 60.0}, {"kind": "train", "env_steps": 2000, "train_seconds": 61.0}]
    with pytest.raises(RuntimeError, match="--layout-iterations"):
        train_rate(_write(tmp_path / "metrics.jsonl", rows))


@pytest.mark.slow
def test_side_by_side_bench_trains_both_and_times_the_layout_hook():
    from inferact.harness.bench_layout import bench_layout_vs_tracker

    side = bench_layout_vs_tracker("proc:sit:0.45", "smoke", "native", 8)
    assert side["tracker"]["samples_per_s"] > 0 and side["layout"]["samples_per_s"] > 0
    assert side["layout_over_tracker"] == pytest.approx(side["layout"]["samples_per_s"] / side["tracker"]["samples_per_s"])
    assert {"absorb", "start_window", "finish_window", "frame_value"} <= set(side["layout"]["hook_seconds"])
    assert side["layout"]["windows"] >= 1 and "curve" not in side["layout"]["hook_seconds"]
