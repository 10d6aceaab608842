"""Suite runner placement: GPU discovery, round-robin assignment, one run per GPU at a time, CPU fallback."""

import json
import sys

import pytest

from inferact.errors import InferactError
from inferact.harness import devices
from inferact.harness.devices import RunOutcome, RunSpec, assign_runs, launch_runs, visible_gpus


def failed_runs(outcomes: list[RunOutcome]) -> list[RunOutcome]:
    """The outcomes with a non-zero exit status."""
    return [o for o in outcomes if not o.ok]


def test_visible_gpus_reads_cuda_visible_devices(monkeypatch):
    assert visible_gpus({"CUDA_VISIBLE_DEVICES": "0,2"}) == [0, 2]
    assert visible_gpus({"CUDA_VISIBLE_DEVICES": " 3 "}) == [3]
    assert visible_gpus({"CUDA_VISIBLE_DEVICES": ""}) == []
    assert visible_gpus({"CUDA_VISIBLE_DEVICES": "-1"}) == []
    assert visible_gpus({"CUDA_VISIBLE_DEVICES": "1,-1,2"}) == [1]  # CUDA stops at the first invalid index
    with pytest.raises(InferactError, match="not a GPU index"):
        visible_gpus({"CUDA_VISIBLE_DEVICES": "GPU-8f2c1a"})
    with pytest.raises(InferactError, match="repeats"):
        visible_gpus({"CUDA_VISIBLE_DEVICES": "0,0"})
    query = devices._query_nvidia_smi
    monkeypatch.setattr(devices, "_query_nvidia_smi", lambda: [0, 1, 2, 3])
    assert visible_gpus({}) == [0, 1, 2, 3]
    monkeypatch.setattr(devices.shutil, "which", lambda name: None)
    assert query() == []  # no nvidia-smi: no GPUs


def test_assign_runs_round_robin():
    assert assign_runs(list("abcde"), [3, 5]) == [("a", 3), ("b", 5), ("c", 3), ("d", 5), ("e", 3)]
    assert assign_runs(["a", "b"], []) == [("a", None), ("b", None)]
    assert assign_runs([], [0]) == []


def _probe(tmp_path, name, seconds=0.6, code=0):
    """A run that records its CUDA_VISIBLE_DEVICES and start/end times, sleeps, and exits with ``code``."""
    script = (
        "import json, os, sys, time; t0 = time.time(); time.sleep(%r); "
        "json.dump({'gpu': os.environ.get('CUDA_VISIBLE_DEVICES'), 'extra': os.environ.get('PROBE'), "
        "'start': t0, 'end': time.time()}, open(sys.argv[1], 'w')); print('done'); sys.exit(%d)" % (seconds, code)
    )
    return RunSpec(name=name, command=(sys.executable, "-c", script, str(tmp_path / f"{name}.json")),
                   log_path=tmp_path / "logs" / f"{name}.log", env={"PROBE": name})


def _overlap(a, b):
    return a["start"] < b["end"] and b["start"] < a["end"]


def test_launch_runs_one_per_gpu_at_a_time(tmp_path):
    specs = [_probe(tmp_path, f"r{i}", code=1 if i == 2 else 0) for i in range(4)]
    finished = []
    outcomes = launch_runs(specs, gpus=[4, 7], on_finish=lambda o: finished.append(o.spec.name))
    assert [o.spec.name for o in outcomes] == ["r0", "r1", "r2", "r3"]
    assert [o.gpu for o in outcomes] == [4, 7, 4, 7]
    assert [o.spec.name for o in failed_runs(outcomes)] == ["r2"]
    assert sorted(finished) == ["r0", "r1", "r2", "r3"]
    rec = {s.name: json.loads((tmp_path / f"{s.name}.json").read_text()) for s in specs}
    assert [rec[f"r{i}"]["gpu"] for i in range(4)] == ["4", "7", "4", "7"]
    assert [rec[f"r{i}"]["extra"] for i in range(4)] == ["r0", "r1", "r2", "r3"]
    # Same GPU: one after the other; different GPUs: at the same time.
    assert not _overlap(rec["r0"], rec["r2"]) and not _overlap(rec["r1"], rec["r3"])
    assert _overlap(rec["r0"], rec["r1"])
    assert (tmp_path / "logs" / "r3.log").read_text().strip() == "done"


def test_launch_runs_on_cpu_is_sequential_and_leaves_cuda_env(tmp_path, monkeypatch):
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    specs = [_probe(tmp_path, f"c{i}", seconds=0.2) for i in range(3)]
    outcomes = launch_runs(specs, gpus=[])
    assert all(o.ok and o.gpu is None for o in outcomes)
    rec = [json.loads((tmp_path / f"c{i}.json").read_text()) for i in range(3)]
    assert all(r["gpu"] is None for r in rec)
    assert rec[0]["end"] <= rec[1]["start"] and rec[1]["end"] <= rec[2]["start"]


def test_missing_program_is_reported_before_any_run_starts(tmp_path):
    ok = _probe(tmp_path, "first", seconds=0.0)
    bad = RunSpec(name="bad", command=("no-such-program-inferact",))
    with pytest.raises(InferactError, match="no-such-program-inferact"):
        launch_runs([ok, bad], gpus=[])
    assert not (tmp_path / "first.json").exists()
