"""Suite executors: the local one and Ray (a local Ray, a two-node cluster on this machine, a killed worker).

The Ray acceptance tests run a small Table 1 suite (smoke preset, ``--methods summon_physics,inferact``: the
SUMMON cell, SUMMON in physics after it, INFERACT beside them; no media) and compare its ``table1.csv``
with the local executor's, made once for the module (beside the first Ray run) with a compile cache the later
runs reuse. ``table1.csv`` holds no timings, so equal runs give equal bytes. (b) and (c) of the issue share one
suite call on the two-node cluster. The unit tests (progress line, the cell task, job order, option errors)
need no cluster.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from inferact.cli import main
from inferact.harness.devices import RunSpec
from inferact.harness.executors import RAY_MISSING
from inferact.harness.progress import SuiteProgress

ROOT = Path(__file__).resolve().parents[1]
METHODS = "summon_physics,inferact"
CELL = "table1/{}/sit_h0.45_s0/s0"
SUITE_TIMEOUT_S = 1200


# ---- no cluster ------------------------------------------------------------------------------------

def test_progress_line_counts_cells_and_estimates_the_rest():
    out = io.StringIO()
    p = SuiteProgress(total=4, done=1, stream=out, tty=False)
    assert p.line() == "cells: 1 done / 0 running / 0 failed / 4 total, ETA —"
    p.start("a")
    p.start("b")
    p.started_at -= 60  # the first cell ends a minute into the call
    p.finish("a", ok=True, text="a: ok in 60 s")
    p.finish("b", ok=False)
    assert p.line().startswith("cells: 2 done / 0 running / 1 failed / 4 total, ETA ")
    assert 25 <= p.eta_s() <= 35  # one cell left at two cells a minute
    lines = out.getvalue().splitlines()
    assert "a: ok in 60 s" in lines and lines[-1] == p.line() and not any("\r" in line for line in lines)
    tty = io.StringIO()
    q = SuiteProgress(total=1, stream=tty, tty=True)
    q.start("x")
    q.finish("x", ok=True, text="x: ok")
    q.close()
    assert tty.getvalue().count("\n") == 2 and "\r\033[K" in tty.getvalue()  # redrawn in place, the message above it


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # JAX (imported by conftest) warns on any fork; the child only execs
def test_ray_task_raises_on_a_signal_death_and_returns_an_exit_status(tmp_path, monkeypatch):
    pytest.importorskip("ray")  # `make test` installs the extra; a checkout without it skips the Ray tests
    from inferact.harness.ray_executor import ATTEMPT_MARK, CellKilled, StorageNotShared, attempts, run_cell

    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # what Ray sets in a 1-CPU task: the cell must not inherit it
    script = ("import os, signal, sys; print(os.environ.get('INFERACT_NODE'), os.environ.get('OMP_NUM_THREADS'), "
              "os.environ.get('INFERACT_WORKER_PID') == str(os.getppid())); sys.stdout.flush(); ")
    spec = RunSpec("cell", (sys.executable, "-c", script + "sys.exit(3)"), log_path=tmp_path / "run.log", cwd=tmp_path)
    result = run_cell(spec, {})
    assert result["returncode"] == 3 and result["node"] == "local"  # an error exit is an outcome, not retried
    log = (tmp_path / "run.log").read_text().splitlines()
    assert log[0].startswith(ATTEMPT_MARK) and log[1] == "local None True"
    killed = RunSpec("cell", (sys.executable, "-c", script + "os.kill(os.getpid(), signal.SIGKILL)"),
                     log_path=tmp_path / "run.log", cwd=tmp_path)
    with pytest.raises(CellKilled, match="signal 9"):  # a signal death is what retry_exceptions retries
        run_cell(killed, {})
    assert attempts(spec) == 2
    with pytest.raises(StorageNotShared, match="--storage"):
        run_cell(RunSpec("cell", (sys.executable, "-c", ""), log_path=tmp_path / "nowhere" / "run.log", cwd=tmp_path), {})


def test_summon_physics_waits_for_its_summon_cell_only(tmp_path):
    from inferact.harness.suite_cli import cell_jobs
    from inferact.harness.suites import expand_suite

    cells = expand_suite("table1", "smoke", root=tmp_path, program=("inferact",))
    jobs = {j.spec.name: j for j in cell_jobs(cells)}
    assert jobs[CELL.format("summon")].phase == 0 and jobs[CELL.format("summon")].after == ()
    assert jobs[CELL.format("summon_physics")].after == (CELL.format("summon"),)
    assert jobs[CELL.format("inferact")].after == () and jobs[CELL.format("inferact")].phase == 1
    # a SUMMON cell finished before this call is not waited for
    assert cell_jobs([c for c in cells if c.method.name != "summon"])[0].after == ()


def test_ray_executor_without_ray_is_one_line(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    code = main(["suite", "table1", "--executor", "ray", "--root", str(tmp_path / "runs"), "--no-media"])
    err = capsys.readouterr().err
    assert code == 2 and err == f"error: {RAY_MISSING}\n" and not (tmp_path / "runs").exists()


# ---- Ray clusters ----------------------------------------------------------------------------------

def _suite(root: Path, *extra: str, methods: str = METHODS, env: dict | None = None, wait: bool = True):
    command = [sys.executable, "-m", "inferact", "suite", "table1", "--preset", "smoke", "--methods", methods, "--no-media",
               "--root", str(root), *extra]
    environ = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    if not wait:
        return subprocess.Popen(command, env=environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    done = subprocess.run(command, env=environ, capture_output=True, text=True, timeout=SUITE_TIMEOUT_S)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def _table(root: Path) -> str:
    return (root / "table1" / "results" / "table1.csv").read_text()


def _rows(table: str, methods) -> list[str]:
    lines = table.splitlines()
    return [lines[0]] + [line for line in lines[1:] if line.split(",")[0] in methods]


def _segments(root: Path, method: str) -> list[dict]:
    return json.loads((root / CELL.format(method) / "meta.json").read_text())["segments"]


def _log_nodes(root: Path, method: str) -> list[str]:
    from inferact.harness.ray_executor import ATTEMPT_MARK

    lines = (root / CELL.format(method) / "run.log").read_text().splitlines()
    return [line.split(" on node ")[1].split()[0] for line in lines if line.startswith(ATTEMPT_MARK)]


@pytest.fixture(scope="module")
def ray_env(tmp_path_factory):
    """The suite runs' environment: a private Ray temp folder (short: Ray's socket paths must fit 107 bytes), no
    auth token written to $HOME, and one JAX compile cache for the module's runs that keeps every program (not
    only those over a second), so the runs after the first skip most compiling (same programs, same numbers)."""
    pytest.importorskip("ray")
    tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    env = {"RAY_TMPDIR": tmp, "RAY_AUTH_MODE": "disabled",  # a cluster of this machine's processes, gone after the test
           "JAX_COMPILATION_CACHE_DIR": str(tmp_path_factory.mktemp("jax_cache")), "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    with pytest.MonkeyPatch.context() as mp:
        for key, value in env.items():
            mp.setenv(key, value)
        yield env
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)


class Background:
    """A suite run going on beside the tests; :meth:`table` waits for it."""

    def __init__(self, root: Path, env: dict):
        self.root, self.started = root, time.perf_counter()
        self.proc = _suite(root, env=env, wait=False)
        self._table: str | None = None

    def table(self) -> str:
        if self._table is None:
            out, _ = self.proc.communicate(timeout=SUITE_TIMEOUT_S)
            assert self.proc.returncode == 0, out[-3000:]
            print(f"local executor: {time.perf_counter() - self.started:.0f} s")
            self._table = _table(self.root)
        return self._table

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=60)


@pytest.fixture(scope="module")
def local_table(tmp_path_factory, ray_env):
    """The local executor's table of the small suite. It runs in the background while the first Ray test runs: the
    local executor runs one cell at a time, which leaves the second core of a 2-core machine to the Ray run."""
    run = Background(tmp_path_factory.mktemp("local"), ray_env)
    yield run
    run.stop()


@pytest.mark.slow
def test_local_ray_gives_the_local_executors_table(local_table, ray_env, tmp_path):
    """(a) No --address: a local Ray started for the call (this machine's CPUs, 1 per cell); same table1.csv."""
    done = _suite(tmp_path, "--executor", "ray", env=ray_env)
    assert _table(tmp_path) == local_table.table()
    assert "ray: 1 node(s)" in done.stdout and "cells: 3 done / 0 running / 0 failed / 3 total" in done.stdout
    for method in ("summon_physics", "inferact"):  # each segment names the Ray node and worker it ran in
        (segment,) = _segments(tmp_path, method)
        assert segment["node"] == _log_nodes(tmp_path, method)[0] and segment["worker_pid"] != segment["pid"]
        assert segment["status"] == "finished"


@pytest.fixture(scope="module")
def two_nodes(ray_env):
    """Two Ray nodes of 1 CPU each on this machine (``ray.cluster_utils.Cluster``): head and one worker node."""
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    worker = cluster.add_node(num_cpus=1)
    yield cluster, {cluster.head_node.node_id, worker.node_id}
    cluster.shutdown()


@pytest.mark.slow
def test_two_node_cluster_places_cells_on_both_and_a_killed_worker_resumes(local_table, two_nodes, ray_env, tmp_path):
    """(b) + (c) in one suite call (one run of the suite, not two): SUMMON and INFERACT start together, so with
    1 CPU per node they land on different nodes; the SUMMON-in-physics cell's Ray worker (its pid from the cell's
    meta.json) is SIGKILLed after the cell's first checkpoint: Ray retries the task, the rerun resumes from that
    checkpoint, and table1.csv is still the local executor's."""
    cluster, nodes = two_nodes
    run = tmp_path / CELL.format("summon_physics")
    tracker = run / "tracker"
    proc = _suite(tmp_path, "--executor", "ray", "--address", cluster.address, "--retries", "1", env=ray_env, wait=False)
    try:
        deadline = time.time() + SUITE_TIMEOUT_S
        while not (tracker / "checkpoints" / "ckpt_0000000003").is_dir():
            assert proc.poll() is None, proc.stdout.read()[-3000:]
            assert time.time() < deadline, "no checkpoint in time"
            time.sleep(0.05)
        assert not (tracker / "summary.json").exists(), "the cell finished before it could be killed"
        segment = _segments(tmp_path, "summon_physics")[-1]
        before = [line for line in (tracker / "metrics.jsonl").read_text().splitlines() if line.strip()]
        os.kill(segment["worker_pid"], signal.SIGKILL)
        time.sleep(0.5)  # the cell dies with its worker (PR_SET_PDEATHSIG): its checkpoints are now final
        saved = [p for p in (tracker / "checkpoints").iterdir() if p.name.startswith("ckpt_")]
        out, _ = proc.communicate(timeout=SUITE_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    assert _table(tmp_path) == local_table.table()
    # placement: the two cells that started together ran on the two nodes, as their logs and meta.json say
    assert {_log_nodes(tmp_path, "summon")[0], _log_nodes(tmp_path, "inferact")[0]} == nodes
    assert _segments(tmp_path, "inferact")[0]["node"] == _log_nodes(tmp_path, "inferact")[0]
    # the retry: a second attempt in another worker, the killed segment recorded as interrupted
    first, second = _segments(tmp_path, "summon_physics")
    assert (first["status"], second["status"]) == ("interrupted", "finished") and first["worker_pid"] == segment["worker_pid"]
    assert second["worker_pid"] != first["worker_pid"] and second["node"] in nodes and len(_log_nodes(tmp_path, "summon_physics")) == 2
    assert "2 attempts" in out
    # ...which resumed from the latest checkpoint at the kill (3, or 6 if the last iterations were that quick):
    # the records up to it are the killed attempt's own, and every iteration is logged once
    latest = max(int(p.name.split("_")[1]) for p in saved)
    after = [line for line in (tracker / "metrics.jsonl").read_text().splitlines() if line.strip()]
    def train(lines):
        return [line for line in lines if json.loads(line).get("kind") == "train"]

    assert [json.loads(line)["iteration"] for line in train(after)] == list(range(1, 7))
    assert latest >= 3 and [line for line in train(after) if line in before] == train(after)[:latest], (latest, before, after)
