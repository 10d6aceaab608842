"""Checkpoints of the whole PPO train state as plain ``.npz`` + JSON.

Each checkpoint is a folder ``ckpt_<iteration>/`` with ``state.npz`` (every
pytree leaf, exact bytes, no pickle), ``manifest.json`` (leaf paths, shapes,
dtypes, so a mismatch is reported instead of silently mis-loaded) and
``config.json`` (the PPO + network config that wrote it). Folders are written
under a temporary name and renamed, so a crash never leaves a half checkpoint
as the latest. Loading fills a template train state of the same structure (the
freshly initialised one), which keeps the code independent of the env's state
type; if the env state was not saved the template's (freshly reset) one is kept.
A checkpoint may also hold named ``extras``: other pytrees that must be restored together with
the train state (the layout generator's state), each as ``<name>.npz`` in the same folder, so
one rename makes them all appear at once. Old folders are removed by renaming them away first,
so a checkpoint under its final name is never half deleted either.
Checkpoints written before the observation normaliser became brax's running
statistics (leaves ``count``/``mean``/``m2``) are converted on load.
A *slim* checkpoint (:func:`write_slim_checkpoint`, manifest ``"slim": true``) is what a suite publishes
into ``results/``: the value network, the optimiser state and the env state are dropped (the cpu
tracker's 10 MB become 1.7 MB), so it evaluates, renders and exports the controller (the dropped leaves
are filled from the template on load) but can never continue training.
Not brax.io.model: that pickles the params alone, with no shape check and no env state.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from inferact.errors import InferactError
from inferact.rl.config import PPOConfig

_NAME = re.compile(r"^ckpt_(\d+)$")
_ENV_PREFIX = ".env_state"
FORMAT = 1
SLIM_DROPPED = (".value_params", ".opt_state", _ENV_PREFIX)
"""Train-state leaves a slim checkpoint leaves out: nothing that evaluates the policy reads them."""


def _is_key(leaf: Any) -> bool:
    return hasattr(leaf, "dtype") and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def _flatten(tree: Any) -> tuple[list[tuple[str, Any]], Any]:
    leaves, treedef = jax.tree_util.tree_flatten_with_path(tree)
    return [(jax.tree_util.keystr(path), leaf) for path, leaf in leaves], treedef


def list_checkpoints(directory: str | Path) -> list[Path]:
    """Complete checkpoints in ``directory``, oldest first."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = []
    for p in directory.iterdir():
        m = _NAME.match(p.name)
        if m and (p / "manifest.json").is_file():
            found.append((int(m.group(1)), p))
    return [p for _, p in sorted(found)]


def latest_checkpoint(directory: str | Path) -> Path | None:
    """The newest complete checkpoint, or None."""
    found = list_checkpoints(directory)
    return found[-1] if found else None


def _to_arrays(tree: Any, skip_prefix: str | None = None) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Every leaf of ``tree`` as a host array (PRNG keys as their key data) and its manifest entry."""
    named, _ = _flatten(tree)
    arrays, manifest = {}, []
    for i, (key, leaf) in enumerate(named):
        if skip_prefix is not None and key.startswith(skip_prefix):
            continue
        is_key = _is_key(leaf)
        value = np.asarray(jax.device_get(jax.random.key_data(leaf) if is_key else leaf))
        name = f"leaf_{i:05d}"
        arrays[name] = value
        manifest.append({"key": key, "name": name, "shape": list(value.shape), "dtype": str(value.dtype),
                         "prng_key": bool(is_key)})
    return arrays, manifest


def _remove(path: Path) -> None:
    """Delete a checkpoint folder: renamed to a hidden temporary name first, so no reader sees it half gone."""
    doomed = path.with_name(f".tmp_del_{path.name}_{os.getpid()}")
    os.replace(path, doomed)
    shutil.rmtree(doomed, ignore_errors=True)


def save_checkpoint(directory: str | Path, train_state: Any, config: PPOConfig, keep: int = 3,
                    include_env_state: bool = True, extra_meta: dict | None = None,
                    extras: dict[str, Any] | None = None) -> Path:
    """Write ``train_state`` (and each of ``extras``, by name) as ``directory/ckpt_<step>``; keep only the latest ``keep``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    step = int(jax.device_get(train_state.step))
    arrays, manifest = _to_arrays(train_state, None if include_env_state else _ENV_PREFIX)
    final = directory / f"ckpt_{step:010d}"
    tmp = directory / f".tmp_ckpt_{step:010d}_{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir()
        np.savez(tmp / "state.npz", **arrays)
        stored_extras = {}
        for name, tree in (extras or {}).items():
            if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or name == "state":
                raise ValueError(f"checkpoint extra name {name!r} must be lower-case letters, digits, '_' (not 'state')")
            extra_arrays, stored_extras[name] = _to_arrays(tree)
            np.savez(tmp / f"{name}.npz", **extra_arrays)
        meta = {"format": FORMAT, "step": step, "env_steps": step * config.batch_size,
                "env_state_saved": bool(include_env_state), "saved_at": time.time(),
                "jax_version": jax.__version__, "leaves": manifest, "extras": stored_extras, **(extra_meta or {})}
        (tmp / "config.json").write_text(json.dumps(config.to_dict(), indent=2))
        (tmp / "manifest.json").write_text(json.dumps(meta, indent=1))
        if final.exists():
            _remove(final)
        os.replace(tmp, final)
    except BaseException:  # an interrupt mid-write leaves no temporary folder behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for old in list_checkpoints(directory)[:-max(1, keep)]:
        _remove(old)
    return final


def _under(key: str, prefixes) -> bool:
    return any(key == p or key.startswith(p + ".") or key.startswith(p + "[") for p in prefixes)


def _write_subset(src: Path, dest: Path, dropped: tuple[str, ...], manifest: dict) -> Path:
    """Checkpoint ``src`` without the train-state leaves under ``dropped`` (every extra kept) at ``dest``, its
    manifest updated with ``manifest``; works on the files alone and is written under a temporary name and renamed,
    as every checkpoint is."""
    verify_checkpoint(src)
    meta = _read_manifest(src)
    kept = [e for e in meta["leaves"] if not _under(e["key"], dropped)]
    tmp = dest.with_name(f".tmp_{dest.name}_{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir(parents=True)
        with np.load(src / "state.npz", allow_pickle=False) as stored:
            np.savez(tmp / "state.npz", **{e["name"]: stored[e["name"]] for e in kept})
        for name in ("config.json", *(f"{extra}.npz" for extra in meta.get("extras", {}))):
            shutil.copyfile(src / name, tmp / name)
        (tmp / "manifest.json").write_text(json.dumps({**meta, "leaves": kept, **manifest}, indent=1))
        if dest.exists():
            _remove(dest)
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def write_slim_checkpoint(src: str | Path, dest: str | Path) -> Path:
    """Write checkpoint ``src`` as the evaluation-only checkpoint folder ``dest``; returns ``dest``.

    Kept: the policy parameters, the observation normaliser, the step (and the episode counters and rng, a few
    bytes) and every extra (a layout run's generator state); dropped: :data:`SLIM_DROPPED`. Works on the files
    alone (no template, no env), so a suite can publish a run without building it.
    """
    return _write_subset(Path(src), Path(dest), SLIM_DROPPED,
                         {"env_state_saved": False, "slim": True, "slim_dropped": list(SLIM_DROPPED)})


def write_trainable_checkpoint(src: str | Path, dest: str | Path) -> Path:
    """Write checkpoint ``src`` without its envs' state at ``dest``: policy, critic, optimiser, normaliser, rng and
    every extra, so training continues from it (on freshly reset envs, as after ``ppo.checkpoint_env_state=false``).

    The envs' state is left out because it holds the reference poses of the clip being tracked (licensed motion
    data is never published); it is also the only part a continuation can rebuild. About 4x a slim checkpoint.
    """
    return _write_subset(Path(src), Path(dest), (_ENV_PREFIX,), {"env_state_saved": False})


def is_slim(path: str | Path) -> bool:
    """Whether the checkpoint at ``path`` is an evaluation-only (published) one."""
    return bool(_read_manifest(Path(path)).get("slim"))


def check_trainable(path: str | Path) -> Path:
    """``path``, or a one-line error when it is a slim checkpoint (no critic, optimiser or envs to continue)."""
    if is_slim(path):
        raise InferactError(f"{path} is a published evaluation-only checkpoint; training cannot continue from it")
    return Path(path)


def _slim_dropped(meta: dict, key: str) -> bool:
    """A leaf a slim checkpoint left out on purpose (filled from the template); in any other checkpoint, none is."""
    return bool(meta.get("slim")) and _under(key, meta.get("slim_dropped", SLIM_DROPPED))


def _read_manifest(path: Path) -> dict:
    try:
        return json.loads((path / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise InferactError(f"cannot read checkpoint {path} ({exc}); delete it or resume from another one") from None


def checkpoint_extras(path: str | Path) -> tuple[str, ...]:
    """Names of the extra pytrees a checkpoint holds (none for checkpoints written before extras existed)."""
    return tuple(_read_manifest(Path(path)).get("extras", {}))


def env_state_saved(path: str | Path) -> bool:
    """Whether the checkpoint at ``path`` holds the envs' state (``ppo.checkpoint_env_state``); a resume from one
    that does not continues on freshly reset envs."""
    return bool(_read_manifest(Path(path)).get("env_state_saved", True))


def verify_checkpoint(path: str | Path) -> Path:
    """Read every byte of a checkpoint (manifest and each array) so a damaged one is refused before any env is built."""
    path = Path(path)
    try:
        meta = json.loads((path / "manifest.json").read_text())
        for file, leaves in (("state", meta["leaves"]), *meta.get("extras", {}).items()):
            with np.load(path / f"{file}.npz", allow_pickle=False) as stored:
                for entry in leaves:
                    stored[entry["name"]]
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        raise InferactError(f"cannot read checkpoint {path} ({type(exc).__name__}: {exc}); it is damaged, delete it or "
                            "resume from another one") from None
    return path


def verify_latest(run_dir: str | Path, directories: tuple[str, ...] = ("checkpoints", "layout_checkpoints")) -> None:
    """:func:`verify_checkpoint` on the latest checkpoint of each of a run folder's checkpoint directories."""
    for directory in directories:
        latest = latest_checkpoint(Path(run_dir) / directory)
        if latest is not None:
            verify_checkpoint(latest)


def _convert_legacy_normalizer(entries: dict, stored: Any, wanted: set[str]) -> dict[str, np.ndarray]:
    """brax running-statistics leaves for each old ``<prefix>.count/.mean/.m2`` normaliser.

    Pops the old ``count`` and ``m2`` entries from ``entries`` (``mean`` keeps its name).
    """
    out = {}
    for key in [k for k in entries if k.endswith(".m2")]:
        prefix = key[:-len(".m2")]
        if prefix + ".summed_variance" not in wanted or prefix + ".count" not in entries:
            continue
        m2 = np.asarray(stored[entries.pop(key)["name"]], np.float32)
        count = int(np.asarray(stored[entries.pop(prefix + ".count")["name"]]))
        std = np.clip(np.sqrt(m2 / count), 1e-4, 1e6) if count > 0 else np.ones_like(m2)
        out.update({prefix + ".summed_variance": m2, prefix + ".std": std.astype(np.float32),
                    prefix + ".count.hi": np.asarray(count >> 32, np.uint32),
                    prefix + ".count.lo": np.asarray(count & 0xFFFFFFFF, np.uint32),
                    prefix + ".std_eps": np.zeros((), np.float32)})
    return out


def _open_checkpoint(path: Path, extra: str | None = None) -> tuple[dict, Any]:
    """(manifest, open .npz) of a checkpoint folder: the train state, or the named extra's leaves; a missing or
    truncated file is a one-line error."""
    meta = _read_manifest(path)
    if extra is not None:
        if extra not in meta.get("extras", {}):
            raise InferactError(f"checkpoint {path} holds no {extra} state; it was written by an older inferact or another command")
        meta = {**meta, "leaves": meta["extras"][extra], "env_state_saved": True}
    try:
        return meta, np.load(path / f"{extra or 'state'}.npz", allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:  # e.g. a truncated state.npz
        raise InferactError(f"cannot read checkpoint {path} ({exc}); delete it or resume from another one") from None


NEW_METRICS = ("penetration", "penetrated")
"""Env-state metrics added after checkpoints were written: a step's outputs, recomputed every step, so a
checkpoint without them resumes with the template's zeros."""


def _new_metric(key: str) -> bool:
    return key.startswith(f"{_ENV_PREFIX}.metrics[") and any(f"['{m}']" in key for m in NEW_METRICS)


def load_checkpoint(path: str | Path, template: Any, extra: str | None = None, training: bool = False,
                    new_leaves: tuple[str, ...] = ()) -> Any:
    """A train state shaped like ``template`` with the leaves stored at ``path`` (``extra``: that named extra instead).
    ``new_leaves``: keys of leaves added to the state after checkpoints were written; one the checkpoint lacks
    keeps the template's value.

    Raises :class:`InferactError` if the stored structure, shapes or dtypes differ
    (e.g. the network or num_envs changed since the checkpoint was written), or if the
    checkpoint holds no ``extra`` of that name. A slim checkpoint's dropped leaves come from ``template``;
    ``training``: the state is to be trained on, which a slim checkpoint refuses (its critic and optimiser
    are gone, so training would silently restart them).
    """
    path = Path(path)
    if training:
        check_trainable(path)
    meta, stored = _open_checkpoint(path, extra)
    try:
        return _fill_template(path, meta, stored, template, new_leaves)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:  # a member cut short or missing
        if isinstance(exc, InferactError):
            raise
        raise InferactError(f"cannot read checkpoint {path} ({type(exc).__name__}: {exc}); it is damaged, delete it or "
                            "resume from another one") from None


def _fill_template(path: Path, meta: dict, stored, template: Any, new_leaves: tuple[str, ...] = ()) -> Any:
    entries = {e["key"]: e for e in meta["leaves"]}
    named, treedef = _flatten(template)
    leaves = []
    with stored:
        converted = _convert_legacy_normalizer(entries, stored, {key for key, _ in named})
        for key, leaf in named:
            entry = entries.pop(key, None)
            if entry is None and key in converted:
                value = converted[key]
            elif entry is None:
                if (key.startswith(_ENV_PREFIX) and not meta["env_state_saved"]) or _slim_dropped(meta, key) \
                        or _new_metric(key) or key in new_leaves:
                    leaves.append(leaf)
                    continue
                raise InferactError(f"checkpoint {path} has no value for {key}; it was written by a different "
                                    "network/env setup, so start a fresh run or use matching settings")
            else:
                value = stored[entry["name"]]
            want = np.asarray(jax.random.key_data(leaf)) if _is_key(leaf) else leaf
            want_shape, want_dtype = tuple(np.shape(want)), str(np.asarray(want).dtype) if not hasattr(want, "dtype") else str(want.dtype)
            if tuple(value.shape) != want_shape or str(value.dtype) != want_dtype:
                raise InferactError(f"checkpoint {path}: {key} is {value.dtype}{list(value.shape)} but this run needs "
                                    f"{want_dtype}{list(want_shape)}; the config changed since it was saved "
                                    "(see its config.json), so match it or start a fresh run")
            arr = jnp.asarray(value)
            leaves.append(jax.random.wrap_key_data(arr, impl=jax.random.key_impl(leaf)) if _is_key(leaf) else arr)
    if entries:
        extra = ", ".join(sorted(entries)[:3])
        raise InferactError(f"checkpoint {path} holds values this run does not have ({extra}...); "
                            "it was written by a different network/env setup")
    return jax.tree_util.tree_unflatten(treedef, leaves)


def load_model_params(path: str | Path, networks) -> Any:
    """Only the policy, critic and observation normaliser of a checkpoint, as ``ModelParams``.

    Needs no env: this is how a policy trained on one physics backend is evaluated on the other
    (their env states differ, their networks do not)."""
    from inferact.rl.networks import ModelParams
    from inferact.rl.normalizer import init_normalizer

    policy, value = networks.init(jax.random.PRNGKey(0))
    template = {"policy_params": policy, "value_params": value, "normalizer": init_normalizer(networks.observation_size)}
    path = Path(path)
    meta, stored = _open_checkpoint(path)
    entries = {e["key"]: e for e in meta["leaves"]}
    out = {}
    with stored:
        for field, sub in template.items():
            named, treedef = _flatten(sub)
            leaves = []
            for key, leaf in named:
                entry = entries.get(f".{field}{key}")
                if entry is None and _slim_dropped(meta, f".{field}{key}"):  # a published checkpoint has no critic
                    leaves.append(leaf)
                    continue
                if entry is None or tuple(entry["shape"]) != tuple(np.shape(leaf)):
                    raise InferactError(f"checkpoint {path} does not hold a {field} matching this network ({key}); "
                                        "evaluate it with the run's own config")
                leaves.append(jnp.asarray(stored[entry["name"]]))
            out[field] = jax.tree_util.tree_unflatten(treedef, leaves)
    return ModelParams(normalizer=out["normalizer"], policy=out["policy_params"], value=out["value_params"])
