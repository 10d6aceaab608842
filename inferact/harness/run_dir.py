"""Run folders: one deterministic directory per (suite, method, motion, seed) with its config and provenance.

Layout: ``<root>/<suite>/<method>/<motion>/s<seed>/`` holding ``config.json``
(everything needed to rerun it), ``meta.json`` (command line, git state,
package versions, device, start/end time) and the run's outputs.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import platform
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any, Sequence

from inferact.errors import InferactError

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
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")
    tmp.replace(path)  # never leave a half-written file behind
    return path


def write_config(run_dir: str | Path, config: Any) -> Path:
    """Write ``config.json`` (dataclasses, paths and numpy values are converted)."""
    return _write_json(Path(run_dir) / "config.json", config)


def write_meta(run_dir: str | Path, argv: Sequence[str] | None = None, device: str | None = None, **extra: Any) -> dict[str, Any]:
    """Write ``meta.json`` at the start of a run: command line, git state, versions, device, start time.

    ``device`` defaults to JAX's first device (importing JAX); runs that never
    use JAX (kinematic previews) say so instead of paying for the import. ``extra`` fields
    (e.g. the physics backend) are recorded as given.
    """
    meta = {
        "argv": list(sys.argv if argv is None else argv),
        "git": git_state(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": package_versions(),
        "device": device_string() if device is None else device,
        "start_time": _now(),
        "end_time": None,
        "status": "running",
        **extra,
    }
    _write_json(Path(run_dir) / "meta.json", meta)
    return meta


def finish_meta(run_dir: str | Path, status: str = "ok", **extra: Any) -> dict[str, Any]:
    """Add the end time, a final status and any extra fields (e.g. wall time, outputs) to ``meta.json``."""
    path = Path(run_dir) / "meta.json"
    meta = json.loads(path.read_text()) if path.is_file() else {}
    meta.update(extra)
    meta["end_time"] = _now()
    meta["status"] = status
    _write_json(path, meta)
    return meta
