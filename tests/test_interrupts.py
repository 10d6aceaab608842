"""Interrupts of the long commands: SIGINT during a run, then the same command again.

The rerun's outputs equal an uninterrupted run's (byte for byte for media; record for record,
timings aside, for summaries), no file under its final name is ever incomplete, and meta.json
records the interrupted segment. Inputs are tiny so each test takes seconds of work, except the
Table 1 one: a smoke layout run interrupted and finished (about a minute and a half on 2 cores), its
reference the smoke layout run the layout tests share.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from run_outputs import OutputWatcher, records, timeless

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")


def _inferact(*args: str) -> list[str]:
    return [sys.executable, "-m", "inferact", *args]


def _no_temporaries(folder: Path) -> None:
    left = [p for p in folder.rglob("*") if ".tmp" in p.name]
    assert not left, f"temporary files left behind: {left}"


def _timeless(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    """Two short sit clips and a one-object catalogue: SUMMON takes seconds on them."""
    from inferact.cli import main

    d = tmp_path_factory.mktemp("clips")
    for h in ("0.40", "0.50"):
        assert main(["motion", "export", f"proc:sit:{h}", "--start", "2", "--end", "4.5", "--out", str(d / "clips" / f"sit{h}.npz")]) == 0
    (d / "objects").mkdir()
    from inferact.scene.catalogue import get_object, spec_to_dict

    (d / "objects" / "chair_dining.json").write_text(json.dumps(spec_to_dict(get_object("chair_dining"))))
    return d


@pytest.mark.slow
def test_summon_suite_interrupted_then_rerun_equals_uninterrupted(clips, tmp_path):
    args = ("baseline", "summon-suite", "--motions", str(clips / "clips"), "--objects", str(clips / "objects"))
    reference = subprocess.run(_inferact(*args, "--out", str(tmp_path / "ref")), env=ENV, capture_output=True, text=True, timeout=600)
    assert reference.returncode == 0, reference.stderr
    out = tmp_path / "run"
    proc = subprocess.Popen(_inferact(*args, "--out", str(out)), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # the first motion's record line: one record is on disk
    assert "sit_h0.40_s0" in first, first + proc.stderr.read()
    time.sleep(random.uniform(0.0, 0.3))
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    partial = json.loads((out / "summary.json").read_text())
    assert [r["motion"] for r in partial] == ["sit_h0.40_s0"]
    assert json.loads((out / "meta.json").read_text())["status"] == "stopped"
    _no_temporaries(out)
    report = subprocess.run(_inferact("baseline", "summon-report", str(out), "--out", str(tmp_path / "rep")), env=ENV,
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 2 and "incomplete" in report.stderr  # never "1 of 1" from half a suite
    rerun = subprocess.run(_inferact(*args, "--out", str(out)), env=ENV, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert "kept from the earlier run" in rerun.stdout
    got, want = json.loads((out / "summary.json").read_text()), json.loads((tmp_path / "ref" / "summary.json").read_text())
    assert _timeless(got) == _timeless(want)
    meta = json.loads((out / "meta.json").read_text())
    assert [s["status"] for s in meta["segments"]] == ["interrupted", "finished"] and meta["status"] == "finished"


PREVIEW = ("preview", "--motion", "proc:sit:0.45", "--end", "3", "--width", "64", "--height", "48", "--fast", "--quiet")


def test_preview_interrupted_never_leaves_a_partial_video(tmp_path):
    from readers import probe_video

    reference = subprocess.run(_inferact(*PREVIEW, "--out", str(tmp_path / "ref")), env=ENV, capture_output=True, text=True, timeout=600)
    assert reference.returncode == 0, reference.stderr
    frames = probe_video(tmp_path / "ref" / "video.mp4")["frames"]
    out = tmp_path / "run"
    proc = subprocess.Popen(_inferact(*PREVIEW, "--out", str(out)), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen_partial = False
    while not (out / "meta.json").exists():  # the run has started work
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    deadline = time.perf_counter() + random.uniform(0.0, 1.0)
    while time.perf_counter() < deadline and proc.poll() is None:
        if (out / "video.mp4").exists():  # under its final name it is always the whole video
            seen_partial |= probe_video(out / "video.mp4")["frames"] != frames
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=120)
    assert not seen_partial
    assert code in (0, 130)
    if code == 130:
        assert json.loads((out / "meta.json").read_text())["status"] == "stopped"
    if (out / "video.mp4").exists():
        assert probe_video(out / "video.mp4")["frames"] == frames
    _no_temporaries(out)
    rerun = subprocess.run(_inferact(*PREVIEW, "--out", str(out)), env=ENV, capture_output=True, text=True, timeout=600)
    if code == 0:  # finished before the signal landed: its result is protected
        assert rerun.returncode == 2 and "--force" in rerun.stderr
        return
    assert rerun.returncode == 0, rerun.stderr  # an interrupted run's outputs are replaced without --force
    assert (out / "video.mp4").read_bytes() == (tmp_path / "ref" / "video.mp4").read_bytes()
    assert (out / "recording.rrd").stat().st_size > 0
    assert [s["status"] for s in json.loads((out / "meta.json").read_text())["segments"]] == ["interrupted", "finished"]


def test_suite_interrupt_reaches_its_runs_and_the_rerun_completes_them(clips, tmp_path):
    """Ctrl-C on a suite terminates its runs (SIGTERM); each records the interrupt, and the relaunch finishes the work."""
    import threading

    from inferact.harness.devices import RunSpec, launch_runs

    out = tmp_path / "cell"
    spec = RunSpec("summon-suite", tuple(_inferact("baseline", "summon-suite", "--motions", str(clips / "clips"),
                                                   "--objects", str(clips / "objects"), "--out", str(out))),
                   env={"PYTHONPATH": str(ROOT)}, log_path=tmp_path / "cell.log")

    def interrupt_after_first_record():
        while not (out / "summary.json").exists():
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_first_record, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        launch_runs([spec], gpus=[])
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "stopped", (tmp_path / "cell.log").read_text()
    assert len(json.loads((out / "summary.json").read_text())) == 1
    _no_temporaries(out)
    (outcome,) = launch_runs([spec], gpus=[])
    assert outcome.ok, (tmp_path / "cell.log").read_text()
    assert [r["motion"] for r in json.loads((out / "summary.json").read_text())] == ["sit_h0.40_s0", "sit_h0.50_s0"]
    assert [s["status"] for s in json.loads((out / "meta.json").read_text())["segments"]] == ["interrupted", "finished"]


def test_interrupt_inside_the_native_physics_is_an_interrupt(tmp_path):
    """Ctrl-C while a host callback (the native physics) runs reaches Python as XLA's runtime error; the run
    records it as interrupted and the command ends as interrupted, not as a failure."""
    import threading

    import jax
    import jax.numpy as jnp
    import numpy as np

    from inferact.runs.interrupts import host_callback
    from inferact.runs.run_dir import run_segment

    started = threading.Event()

    @host_callback
    def physics(x):
        started.set()
        deadline = time.perf_counter() + 120.0
        while time.perf_counter() < deadline:  # Python runs the SIGINT handler between these sleeps: it raises in here
            time.sleep(0.01)
        return np.asarray(x)

    step = jax.jit(lambda x: jax.pure_callback(physics, jax.ShapeDtypeStruct(x.shape, x.dtype), x))
    threading.Thread(target=lambda: started.wait() and os.kill(os.getpid(), signal.SIGINT), daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        with run_segment(tmp_path, ["test"], device="cpu"):
            jax.block_until_ready(step(jnp.zeros(3)))
    assert json.loads((tmp_path / "meta.json").read_text())["status"] == "stopped"


SUITE = ("suite", "table1", "--methods", "inferact", "--no-media")
CELL = Path("table1") / "inferact" / "sit_h0.45_s0" / "s0"
# where in the cell's progress the Ctrl-C lands: its compile, its first checkpoint, its final outputs
MILESTONES = ("meta.json", "checkpoints/ckpt_0000000003", "checkpoints/ckpt_0000000006")


def _without_minutes(path):
    """A Table 1 markdown file with the Minutes column of its tables blanked."""
    out, col = [], None
    for line in path.read_text().splitlines():
        cells = line.split("|")
        if line.startswith("|") and " Minutes " in cells:
            col = cells.index(" Minutes ")
        elif not line.startswith("|"):
            col = None
        elif col is not None and len(cells) > col and not set(cells[col].strip()) <= set("-"):
            cells[col] = " * "
            line = "|".join(cells)
        out.append(line)
    return out


@pytest.mark.slow
def test_suite_table1_interrupted_then_rerun_equals_uninterrupted(layout_smoke_run, tmp_path):
    """Ctrl-C (SIGINT to the suite's process group) at a random point of ``suite table1``, then the same command:
    table1 and the cell's outputs equal an uninterrupted run's (timings aside), no temporary is left and no
    output under its final name is ever incomplete.

    The uninterrupted reference is the smoke layout run (its config.json equals the cell's), tabulated by
    the same command on a root that holds it: the suite reuses a finished run, so that is the table an
    uninterrupted suite writes.
    """
    ref_root = tmp_path / "ref"
    shutil.copytree(layout_smoke_run, ref_root / CELL)
    ref = subprocess.run(_inferact(*SUITE, "--root", str(ref_root)), env=ENV, capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0 and f"already finished: {CELL.as_posix()}" in ref.stdout, ref.stdout + ref.stderr

    rng = random.Random(int(os.environ.get("INFERACT_INTERRUPT_SEED", "11")))
    milestone, delay = rng.choice(MILESTONES), rng.uniform(0.0, 0.25)
    root = tmp_path / "run"
    cmd = _inferact(*SUITE, "--root", str(root))
    with OutputWatcher(root) as watcher:
        proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)  # its own group: the Ctrl-C reaches the suite and its run
        while not (root / CELL / milestone).exists():
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.02)
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=120) == 130, f"the suite finished before the interrupt ({milestone} + {delay:.2f} s)"
        assert not (root / "table1" / "results" / "table1.csv").exists()
        _no_temporaries(root)
        rerun = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=1200)
        assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert not watcher.problems, watcher.problems
    _no_temporaries(root)
    for name in ("table1.csv", "table1.tex"):
        assert (root / "table1" / "results" / name).read_bytes() == (ref_root / "table1" / "results" / name).read_bytes(), name
    # table1.md's per-motion rows carry each cell's training minutes (wall time: an interrupted cell's differ)
    assert _without_minutes(root / "table1" / "results" / "table1.md") == _without_minutes(ref_root / "table1" / "results" / "table1.md")
    cell, want = root / CELL, ref_root / CELL
    assert json.loads((cell / "config.json").read_text()) == json.loads((want / "config.json").read_text())
    for name in ("summary.json", "generator.json"):
        assert timeless(json.loads((cell / name).read_text())) == timeless(json.loads((want / name).read_text())), name
    assert records(cell / "metrics.jsonl") == records(want / "metrics.jsonl")
    segments = [s["status"] for s in json.loads((cell / "meta.json").read_text())["segments"]]
    assert segments[0] == "interrupted" and segments[-1] == "finished", segments
