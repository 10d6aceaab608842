"""Run folders: one deterministic directory per (suite, method, motion, seed) with its config and provenance.

Layout: ``<root>/<suite>/<method>/<motion>/s<seed>/`` holding ``config.json``
(everything needed to rerun it), ``meta.json`` (command line, git state,
package versions, device, start/end time, status, and one segment per invocation: see
:func:`run_segment`) and the run's outputs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import os
import platform
import re
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any, Iterator, Sequence

from inferact.errors import InferactError

NODE_ENV = "INFERACT_NODE"
"""Set by an executor that places runs on machines (the Ray executor: the Ray node id); recorded per segment."""
WORKER_PID_ENV = "INFERACT_WORKER_PID"
"""Set by the Ray executor: the pid of the Ray worker that started this run (its death ends the run)."""
PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "rerun-sdk", "numpy")
_SAFE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
REPO_ROOT = Path(__file__).resolve().parents[2]


def _component(kind: str, value: str) -> str:
    value = str(value)
    if not _SAFE.match(value) or value in (".", ".."):
        raise InferactError(f"{kind} {value!r} can't be a run folder name; use letters, digits, '.', '_', '+' or '-'")
    return value


def run_path(suite: str, method: str, motion: str, seed: int, root: str | Path = "runs") -> Path:
    """The run folder ``<root>/<suite>/<method>/<motion>/s<seed>`` (not created)."""
    if int(seed) != seed or seed < 0:
        raise InferactError(f"seed must be a non-negative integer, got {seed!r}")
    return Path(root) / _component("suite", suite) / _component("method", method) / _component("motion", motion) / f"s{int(seed)}"


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).astimezone().isoformat(timespec="seconds")


def git_state(repo: Path = REPO_ROOT) -> dict[str, Any]:
    """Commit hash and whether tracked files differ from it (None when not in a git checkout)."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=10)
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    if commit.returncode != 0:
        return {"commit": None, "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}


def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def device_string() -> str:
    """What JAX computes on, e.g. ``cpu:TFRT_CPU_0`` or ``gpu:NVIDIA H100 80GB HBM3``."""
    try:
        import jax

        dev = jax.devices()[0]
        return f"{dev.platform}:{getattr(dev, 'device_kind', str(dev))} (x{jax.device_count()})"
    except Exception as exc:  # a broken accelerator setup should not stop a run from recording it
        return f"unavailable ({type(exc).__name__}: {exc})"


def cpu_model() -> str:
    """The processor's model name (Linux /proc/cpuinfo), for the record."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    """The CPU a run computes on and the cores it may use: CPU timings mean little without them."""
    from inferact.sim.config import available_threads

    return {"cpu_model": cpu_model(), "cores": available_threads()}


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    return value


def _write_json(path: Path, data: Any) -> Path:
    from inferact.harness.atomic import atomic_write_json

    return atomic_write_json(path, _jsonable(data))  # never leave a half-written file behind


def write_config(run_dir: str | Path, config: Any) -> Path:
    """Write ``config.json`` (dataclasses, paths and numpy values are converted)."""
    return _write_json(Path(run_dir) / "config.json", config)


# ---- meta.json: provenance, one segment per invocation -----------------------------------------

STATUSES = ("running", "finished", "interrupted", "failed")
"""A run's (and a segment's) status: still running, ended normally, ended by Ctrl-C / SIGTERM, ended by an error."""


def read_meta(run_dir: str | Path) -> dict[str, Any]:
    """``meta.json`` of a run folder ({} when there is none or it is unreadable)."""
    path = Path(run_dir) / "meta.json"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def begin_segment(run_dir: str | Path, argv: Sequence[str] | None = None, device: str | None = None, **extra: Any) -> dict[str, Any]:
    """Record the start of an invocation in ``meta.json`` and return the meta.

    The first invocation writes the top-level provenance (``argv``, ``git``, versions,
    ``device``, ``start_time``), which keeps describing the first segment; every invocation
    (first run and each resume) appends to ``segments`` one ``{start, end, command, commit,
    dirty, status, pid, host}`` (plus ``node`` and ``worker_pid`` under the Ray executor: where the
    segment ran, and the process whose death a retry recovers from). The top-level ``status`` and ``end_time`` follow the latest segment.
    ``device`` defaults to JAX's first device (importing JAX); runs that never use JAX
    (kinematic previews) say so instead of paying for the import. ``extra`` fields (e.g. the
    physics backend) are recorded top-level as given.
    """
    run_dir = Path(run_dir)
    command = list(sys.argv if argv is None else argv)
    git = git_state()
    meta = read_meta(run_dir)
    segment = {"start": _now(), "end": None, "command": command, "commit": git["commit"], "dirty": git["dirty"],
               "status": "running", "pid": os.getpid(), "host": socket.gethostname(), "machine": machine()}
    for key, env in (("node", NODE_ENV), ("worker_pid", WORKER_PID_ENV)):
        if os.environ.get(env):
            segment[key] = int(os.environ[env]) if key == "worker_pid" else os.environ[env]
    if not meta:
        meta = {
            "argv": command,
            "git": git,
            "python": platform.python_version(),
            "platform": platform.platform(),
            "packages": package_versions(),
            "device": device_string() if device is None else device,
            "start_time": segment["start"],
            "end_time": None,
            "status": "running",
            "segments": [],
        }
    legacy = "segments" not in meta  # a meta.json written before segments existed
    segments = meta.setdefault("segments", [])
    if legacy and meta.get("start_time"):
        old_git = meta.get("git") or {}
        segments.append({"start": meta["start_time"], "end": meta.get("end_time"), "command": meta.get("argv"),
                         "commit": old_git.get("commit"), "dirty": old_git.get("dirty"),
                         "status": meta.get("status") if meta.get("status") in STATUSES[1:] else "interrupted"})
    for old in segments:  # a process killed hard (SIGKILL, power) could not record its end
        if old.get("status") == "running":
            old["status"] = "interrupted"
    segments.append(segment)
    meta.update(extra)
    meta["status"], meta["end_time"] = "running", None
    _write_json(run_dir / "meta.json", meta)
    return meta


def end_segment(run_dir: str | Path, status: str, **extra: Any) -> dict[str, Any]:
    """Close the latest segment with ``status`` (one of :data:`STATUSES` but running) and add ``extra`` top-level fields."""
    if status not in STATUSES[1:]:
        raise ValueError(f"segment status must be one of {STATUSES[1:]}, got {status!r}")
    run_dir = Path(run_dir)
    meta = read_meta(run_dir)
    segments = meta.setdefault("segments", [])
    if not segments:
        segments.append({"start": meta.get("start_time"), "end": None, "command": meta.get("argv"), "commit": None,
                         "dirty": None, "status": "running"})
    now = _now()
    segments[-1].update(end=now, status=status)
    meta.update(extra)
    meta["end_time"], meta["status"] = now, status
    _write_json(run_dir / "meta.json", meta)
    return meta


@contextlib.contextmanager
def run_segment(run_dir: str | Path, argv: Sequence[str] | None = None, device: str | None = None, **fields: Any) -> Iterator[dict]:
    """One invocation's segment of ``meta.json``: normal exit -> finished, KeyboardInterrupt -> interrupted, error -> failed.

    Yields a dict; whatever the block puts in it (wall time, outputs) is added to ``meta.json`` at the end.
    """
    from inferact.harness.interrupts import is_interrupt

    begin_segment(run_dir, argv, device, **fields)
    extra: dict[str, Any] = {}
    try:
        yield extra
    except BaseException as exc:
        interrupted = is_interrupt(exc)  # a Ctrl-C inside the native physics reaches here as XLA's runtime error
        end_segment(run_dir, "interrupted" if interrupted else "failed", **extra)
        if interrupted and not isinstance(exc, KeyboardInterrupt):
            raise KeyboardInterrupt from exc
        raise
    end_segment(run_dir, "finished", **extra)


def write_meta(run_dir: str | Path, argv: Sequence[str] | None = None, device: str | None = None, **extra: Any) -> dict[str, Any]:
    """Start a segment (kept for callers written before :func:`run_segment`; prefer the context manager)."""
    return begin_segment(run_dir, argv, device, **extra)


def finish_meta(run_dir: str | Path, status: str = "finished", **extra: Any) -> dict[str, Any]:
    """End the latest segment (kept for callers written before :func:`run_segment`)."""
    return end_segment(run_dir, status, **extra)
