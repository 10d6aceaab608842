"""The train-command skeleton: the steps ``inferact track train``, ``inferact layout train`` and
``inferact summon-physics`` share, written once.

A training command builds its config (:func:`with_minutes` turns ``--minutes`` into the PPO wall-time budget),
decides FRESH / RESUME / FINISHED for its run folder (:func:`training_mode`: a config's :func:`identity`, the
latest checkpoints verified before anything compiles), writes ``config.json`` and trains inside one run segment
that records the physics (:func:`training_segment`, :func:`physics_meta`) and whether training finished.
:func:`run_training` is that whole sequence for a command whose run folder is its training's folder (track,
layout); ``summon-physics`` keeps SUMMON's stage in the same segment and uses the pieces.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Callable, Iterable, Iterator

from inferact.errors import InferactError
from inferact.rl.cpu_stall import warn_if_cpu_stall_risk
from inferact.runs import resume as rs
from inferact.runs.atomic import atomic_write_json
from inferact.runs.run_dir import TRAINING_FINISHED, available_threads, run_segment
from inferact.runs.run_kind import with_kind, without_kind


def identity(config_dict: dict) -> dict:
    """The part of a config that defines a run (a wall-time budget, the recorded run kind and fields added since, at
    the value runs had before them, do not), with the physics in the one form both old and new ``config.json``
    files map to (:func:`inferact.sim.config.flat_physics`)."""
    from inferact.runs.legacy_keys import drop_legacy_defaults
    from inferact.sim.config import flat_physics

    d = json.loads(json.dumps(without_kind(config_dict)))
    if isinstance(d.get("env"), dict):
        d["env"] = flat_physics(d["env"])
    d["ppo"].pop("max_train_seconds", None)
    return drop_legacy_defaults(d)  # a folder written before a field existed resumes while it holds the old value


def with_minutes(cfg, minutes: float | None):
    """``cfg`` with ``--minutes`` as its PPO wall-time budget (``cfg.ppo.max_train_seconds``); None: unchanged."""
    if minutes is None:
        return cfg
    if not 0 < minutes < math.inf:
        raise InferactError(f"--minutes must be a positive number of minutes, got {minutes}; drop it for no time budget")
    return dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, max_train_seconds=60.0 * minutes))


def training_mode(out: Path, config_dict: dict, resume: bool = False, force: bool = False,
                  outputs: Iterable[str] = rs.RUN_OUTPUTS) -> str:
    """FRESH, RESUME or FINISHED for a training of ``config_dict`` in ``out`` (:func:`inferact.runs.resume.training_mode`
    with :func:`identity` and the latest checkpoints verified)."""
    from inferact.rl import checkpoint as ckpt  # JAX: imported when a command trains, not for --help

    return rs.training_mode(out, config_dict, identity, resume=resume, force=force, outputs=outputs,
                            verify_checkpoints=ckpt.verify_latest)


def physics_meta(env_config) -> dict:
    """What meta.json records about the physics: the backend and, on native, its threads."""
    meta = {"backend": env_config.backend}
    if env_config.backend == "native":
        meta["threads"] = env_config.threads or available_threads()
    return meta


@contextlib.contextmanager
def training_segment(out: Path, env_config) -> Iterator[dict]:
    """One run segment of ``out`` (meta.json) with the physics recorded; set the training's end with :func:`finished`."""
    with run_segment(out, sys.argv, **physics_meta(env_config)) as meta:
        yield meta


def short_episode_warning(env_config, motions) -> str | None:
    """Print (to stderr) and return a one-line warning when a clip runs longer than ``env.episode_length`` control
    steps while some episodes start at frame 0: those episodes end at the limit, so the clip's last steps (on the
    sit clips, the stand-up) are trained only from reference-state starts, never from the state the controller's
    own run from frame 0 reaches there (evaluation runs every clip to its end)."""
    from inferact.sim.config import clip_control_steps

    if env_config.first_frame_start_prob <= 0:
        return None
    steps = {m.name: clip_control_steps(m.duration, env_config.control_dt) for m in motions}
    longer = {name: n for name, n in steps.items() if n > env_config.episode_length}
    if not longer:
        return None
    clips = ", ".join(f"{name} ({n} steps)" for name, n in sorted(longer.items()))
    msg = (f"warning: {clips} longer than env.episode_length={env_config.episode_length}: episodes from frame 0 end "
           f"before the clip's last {max(longer.values()) - env_config.episode_length} steps, which only "
           f"reference-state starts train; --set env.episode_length={max(longer.values())} covers the whole clip")
    print(msg, file=sys.stderr, flush=True)
    return msg


def finished(meta: dict, summary: dict) -> None:
    """Record in the segment whether training finished (False: the run is stopped, resumable, not finished)."""
    meta[TRAINING_FINISHED] = bool(summary["finished"])


def run_training(args, out: Path, kind: str, config_dict: dict, env_config, num_envs: int, train: Callable[[bool], dict],
                 outputs: Iterable[str] = rs.RUN_OUTPUTS, check_resume: Callable[[Path], None] | None = None,
                 announce: Callable[[bool], None] | None = None) -> dict | None:
    """The training command's run in ``out`` (its lock held): FINISHED prints so and returns None; otherwise
    ``check_resume(out)`` on a resume, the CPU-stall warning, config.json (with the run ``kind``, see
    :mod:`inferact.runs.run_kind`), ``announce(resume)`` and ``train(resume) -> summary`` in one segment. ``args``
    gives ``resume``, ``force``."""
    mode = training_mode(out, config_dict, resume=args.resume, force=args.force, outputs=outputs)
    if mode == rs.FINISHED:
        print(rs.finished_message(out, args.resume))
        return None
    resume = mode == rs.RESUME
    if resume and check_resume is not None:
        check_resume(out)  # refused before anything is written
    warn_if_cpu_stall_risk(num_envs, env_config.backend)
    atomic_write_json(out / "config.json", with_kind(config_dict, kind))
    if announce is not None:
        announce(resume)
    with training_segment(out, env_config) as meta:
        summary = train(resume)
        finished(meta, summary)
    return summary
