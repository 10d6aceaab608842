"""A layout run's training rate beside the tracker's, on the same clip, preset and machine, in one process.

Both are the real training loops (``train_tracker`` / ``train_layout``, warm start, checkpoints and logging at
their preset's cadence) run for the same number of PPO iterations into temporary folders; only the periodic
evaluations are off in both (the tracker's every ``eval_interval``, the layout run's curve points), as they are
not training. The rate is env steps per wall second between the second and the last ``train`` record (the first
holds the compile). The layout run's per-iteration hook is timed part by part (each part waited for), so the
record says where a gap between the two rates goes: window resets, generator updates, frame value rounds, or the
rollout itself (the layout rollout also returns the generator's and the frame value's per-step values).
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from pathlib import Path


def train_rate(metrics_path: Path) -> dict:
    """Env steps/s between the second and the last ``train`` record of a run's ``metrics.jsonl``."""
    rows = [json.loads(line) for line in metrics_path.read_text().splitlines() if line.strip()]
    train = [r for r in rows if r.get("kind") == "train"]
    if len(train) < 3:
        raise RuntimeError(f"{metrics_path}: {len(train)} train records; time more iterations (--layout-iterations)")
    first, last = train[1], train[-1]
    steps, seconds = last["env_steps"] - first["env_steps"], last["train_seconds"] - first["train_seconds"]
    return {"samples_per_s": steps / seconds, "timed_env_steps": steps, "timed_seconds": seconds}


def _tracker_config(motion: str, preset: str, backend: str, iterations: int):
    from inferact.sim.config import EnvConfig
    from inferact.track.tracker import TrackConfig, resolve_config

    cfg = resolve_config(TrackConfig(motions=(motion,), layout="auto", preset=preset, env=EnvConfig(backend=backend)))
    ppo = dataclasses.replace(cfg.ppo, num_timesteps=iterations * cfg.ppo.batch_size)
    return dataclasses.replace(cfg, ppo=ppo, eval_interval=0, eval=dataclasses.replace(cfg.eval, num_rollouts=1))


def _layout_config(motion: str, preset: str, backend: str, iterations: int):
    from inferact.layout.config import LayoutConfig, resolve_config
    from inferact.scene.catalogue import builtin_objects
    from inferact.sim.config import EnvConfig

    cfg = resolve_config(LayoutConfig(motions=(motion,), variant="full", preset=preset, env=EnvConfig(backend=backend)),
                         len(builtin_objects()))
    ppo = dataclasses.replace(cfg.ppo, num_timesteps=iterations * cfg.ppo.batch_size)
    cfg = dataclasses.replace(cfg, ppo=ppo, curve_interval=10 ** 9, curve_points=0,
                              eval=dataclasses.replace(cfg.eval, num_rollouts=1))
    cfg.validate()
    return cfg


def bench_layout_vs_tracker(motion: str, preset: str, backend: str, iterations: int) -> dict:
    """Train a tracker and a full-variant layout run ``iterations`` PPO iterations each; their rates and the
    layout hook's seconds per part."""
    from inferact.layout import dual
    from inferact.track import tracker

    out = {}
    with tempfile.TemporaryDirectory(prefix="inferact-bench-layout-") as tmp:
        tcfg = _tracker_config(motion, preset, backend, iterations)
        t0 = time.perf_counter()
        tracker.train_tracker(tracker.setup(tcfg), Path(tmp) / "track", progress=False)
        out["tracker"] = {**train_rate(Path(tmp) / "track" / "metrics.jsonl"), "wall_s": time.perf_counter() - t0}
        lcfg = _layout_config(motion, preset, backend, iterations)
        hook: dict[str, float] = {}
        t0 = time.perf_counter()
        dual.train_layout(dual.setup(lcfg), Path(tmp) / "layout", progress=False, hook_seconds=hook)
        rows = [json.loads(x) for x in (Path(tmp) / "layout" / "metrics.jsonl").read_text().splitlines() if x.strip()]
        out["layout"] = {**train_rate(Path(tmp) / "layout" / "metrics.jsonl"), "wall_s": time.perf_counter() - t0,
                         "hook_seconds": {k: round(v, 3) for k, v in sorted(hook.items())},
                         "windows": sum(r.get("kind") == "window" for r in rows),
                         "frame_value_rounds": sum(r.get("kind") == "frame_value" for r in rows),
                         "hold_steps": lcfg.hold_steps, "frame_value_interval": lcfg.frame_value_interval}
    t, lay = out["tracker"]["samples_per_s"], out["layout"]["samples_per_s"]
    return {"motion": motion, "preset": preset, "backend": backend, "iterations": iterations,
            "batch_size": tcfg.ppo.batch_size, "num_envs": tcfg.ppo.num_envs, **out,
            "layout_over_tracker": lay / t, "layout_shortfall": 1.0 - lay / t}
