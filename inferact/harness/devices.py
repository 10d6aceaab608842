"""Spread independent runs (suite cells: method x motion x seed) over the visible GPUs.

Each run is its own subprocess with ``CUDA_VISIBLE_DEVICES`` set to one GPU, so a
run's JAX sees exactly one device (and PPO's data-parallel mesh is that one
device); one run per GPU at a time, the runs of a GPU one after another, all GPUs
at once. Without GPUs the runs go one by one and ``CUDA_VISIBLE_DEVICES`` is
left as it is. This module never imports JAX: initialising a GPU backend in the
parent would reserve memory on every card the children need.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence, TypeVar

from inferact.errors import require

R = TypeVar("R")


@dataclass(frozen=True)
class RunSpec:
    """One independent run: a command line and where its output goes."""

    name: str
    """Label for logs and outcomes (e.g. ``table1/inferact/sit_chair/s0``)."""
    command: tuple[str, ...]
    """Program and arguments (no shell)."""
    log_path: Path | None = None
    """File that receives the run's stdout and stderr (None: inherit the parent's)."""
    env: Mapping[str, str] = field(default_factory=dict)
    """Extra environment variables for this run (on top of the parent's)."""
    cwd: Path | None = None
    """Working directory (None: the parent's)."""


@dataclass(frozen=True)
class RunOutcome:
    """How one run ended."""

    spec: RunSpec
    gpu: int | None
    """The GPU it ran on (its CUDA_VISIBLE_DEVICES), None on CPU."""
    returncode: int
    wall_s: float
    """Seconds from start to exit."""
    node: str | None = None
    """Where it ran, when an executor places runs on machines (the Ray executor: node id and host name)."""
    error: str | None = None
    """Why it ended without an exit status of its own (e.g. its Ray task failed every retry)."""

    @property
    def ok(self) -> bool:
        return self.returncode == 0


def _query_nvidia_smi() -> list[int]:
    exe = shutil.which("nvidia-smi")
    if exe is None:
        return []
    try:
        out = subprocess.run([exe, "--query-gpu=index", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=30, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    return [int(line) for line in out.split() if line.strip().isdigit()]


def visible_gpus(environ: Mapping[str, str] | None = None) -> list[int]:
    """GPU indices runs may use: ``CUDA_VISIBLE_DEVICES`` if set, else what nvidia-smi lists, else [].

    An empty value or ``-1`` means no GPUs. Non-numeric entries (GPU/MIG UUIDs) are
    an :class:`InferactError`, since runs are placed by index.
    """
    environ = os.environ if environ is None else environ
    value = environ.get("CUDA_VISIBLE_DEVICES")
    if value is None:
        return _query_nvidia_smi()
    gpus = []
    for item in (v.strip() for v in value.split(",")):
        if not item:
            continue
        require(item.lstrip("-").isdigit(),
                f"CUDA_VISIBLE_DEVICES={value!r} holds {item!r}, not a GPU index; list numeric indices (e.g. 0,1) to spread runs")
        if int(item) < 0:
            break  # CUDA ignores this entry and everything after it
        gpus.append(int(item))
    require(len(set(gpus)) == len(gpus), f"CUDA_VISIBLE_DEVICES={value!r} repeats a GPU; list each index once")
    return gpus


def assign_runs(runs: Sequence[R], gpus: Sequence[int]) -> list[tuple[R, int | None]]:
    """Round-robin placement: run i goes to ``gpus[i % len(gpus)]``; None for every run when there are no GPUs."""
    if not gpus:
        return [(run, None) for run in runs]
    return [(run, gpus[i % len(gpus)]) for i, run in enumerate(runs)]


def _check_runnable(spec: RunSpec) -> None:
    require(len(spec.command) > 0, f"run {spec.name!r} has an empty command")
    program = spec.command[0]
    cwd = Path(spec.cwd) if spec.cwd is not None else Path.cwd()
    found = (cwd / program).is_file() if os.sep in program else shutil.which(program) is not None
    require(found, f"run {spec.name!r}: program {program!r} not found; install it or give its path")


def _start(spec: RunSpec, gpu: int | None) -> tuple[subprocess.Popen, object | None]:
    env = dict(os.environ, **spec.env)
    if gpu is not None:
        env["CUDA_VISIBLE_DEVICES"] = str(gpu)
    log = None
    if spec.log_path is not None:
        Path(spec.log_path).parent.mkdir(parents=True, exist_ok=True)
        log = open(spec.log_path, "w")
    proc = subprocess.Popen(list(spec.command), env=env, cwd=spec.cwd, stdout=log,
                            stderr=subprocess.STDOUT if log is not None else None)
    return proc, log


def launch_runs(runs: Sequence[RunSpec], gpus: Sequence[int] | None = None,
                on_finish: Callable[[RunOutcome], None] | None = None,
                poll_s: float = 0.1, on_start: Callable[[RunSpec], None] | None = None) -> list[RunOutcome]:
    """Run every spec to completion, at most one per GPU at a time; outcomes in input order.

    ``gpus`` defaults to :func:`visible_gpus`. Placement is :func:`assign_runs`'s
    round-robin, so a rerun lands each run on the same GPU. A failing run does not
    stop the others (check ``outcome.ok``); every program is checked before any
    run starts. On an exception (e.g. Ctrl-C) the runs started here are terminated.
    ``on_start(spec)`` is called as each run starts, ``on_finish(outcome)`` as each ends.
    """
    runs = list(runs)
    for spec in runs:
        _check_runnable(spec)
    gpus = visible_gpus() if gpus is None else list(gpus)
    placed = assign_runs(list(range(len(runs))), gpus)
    # One queue per GPU (a single queue on CPU), each worked through in order.
    queues: dict[int | None, list[int]] = {}
    for index, gpu in placed:
        queues.setdefault(gpu, []).append(index)
    outcomes: list[RunOutcome | None] = [None] * len(runs)
    active: dict[int | None, tuple[int, subprocess.Popen, object | None, float]] = {}
    try:
        while any(queues.values()) or active:
            for gpu, queue in queues.items():
                if gpu not in active and queue:
                    index = queue.pop(0)
                    proc, log = _start(runs[index], gpu)
                    active[gpu] = (index, proc, log, time.perf_counter())
                    if on_start is not None:
                        on_start(runs[index])
            for gpu, (index, proc, log, started) in list(active.items()):
                code = proc.poll()
                if code is None:
                    continue
                if log is not None:
                    log.close()
                del active[gpu]
                outcome = RunOutcome(spec=runs[index], gpu=gpu, returncode=code, wall_s=time.perf_counter() - started)
                outcomes[index] = outcome
                if on_finish is not None:
                    on_finish(outcome)
            if active:
                time.sleep(poll_s)
    except BaseException:
        for _, proc, log, _ in active.values():
            proc.terminate()
        for _, proc, log, _ in active.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
            if log is not None:
                log.close()
        raise
    return outcomes  # type: ignore[return-value]
