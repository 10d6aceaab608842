"""A layout run's training rate beside the tracker's, on the same clip, preset and machine, in one process.

Both are the real training loops (``train_tracker`` / ``train_layout``, warm start, checkpoints and logging at
their preset's cadence) run for the same number of PPO iterations into temporary folders; only the periodic
evaluations are off in both (the tracker's every ``eval_interval``, the layout run's curve points), as they are
not training. The rate is env steps per wall second between two ``train`` records: the first at or after
``warm_iterations`` (by then the layout run's window reset, generator update and frame value round have each
run and compiled once), the last at the end, the same interval for both runs. An hour-long run compiles each
program once, so this is the rate it trains at. The layout run's per-iteration hook is timed call by call (each
part waited for), and the record says where the gap goes: per window, the reset and the generator update; per
frame value round, its training; what is left is the rollout itself (a layout rollout also returns the
generator's and the frame value's per-step values) and the update.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from pathlib import Path


def train_rate(metrics_path: Path, start_iteration: int = 0) -> dict:
    """Env steps/s between the first ``train`` record at or after ``start_iteration`` (and after the first record,
    which holds the compile) and the last one of a run's ``metrics.jsonl``."""
    rows = [json.loads(line) for line in metrics_path.read_text().splitlines() if line.strip()]
    train = [r for r in rows if r.get("kind") == "train"]
    timed = [r for r in train[1:] if r.get("iteration", 0) >= start_iteration]
    if len(timed) < 2:
        raise RuntimeError(f"{metrics_path}: {len(timed)} train records at or after iteration {start_iteration}; "
                           "time more iterations (--layout-iterations)")
    first, last = timed[0], timed[-1]
    steps, seconds = last["env_steps"] - first["env_steps"], last["train_seconds"] - first["train_seconds"]
    return {"samples_per_s": steps / seconds, "timed_env_steps": steps, "timed_seconds": seconds,
            "timed_iterations": [first.get("iteration"), last.get("iteration")]}


def hook_breakdown(calls: dict[str, list], first: int, last: int) -> dict:
    """Per hook part: calls and seconds inside iterations (first, last], and its first call's seconds (compile)."""
    out = {}
    for part, rows in sorted(calls.items()):
        inside = [s for it, s in rows if first < it <= last]
        out[part] = {"calls": len(inside), "seconds": round(sum(inside), 3),
                     "per_call_s": round(sum(inside) / len(inside), 4) if inside else None,
                     "first_call_s": round(rows[0][1], 3)}
    return out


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


def warm_iterations(config) -> int:
    """PPO iterations after which every program of a layout run has run once: a frame value round and a whole
    window after it (the tracker is timed over the same iterations)."""
    window = -(-config.hold_steps // config.ppo.unroll_length)
    return config.frame_value_interval + window + 2


def bench_layout_vs_tracker(motion: str, preset: str, backend: str, iterations: int | None = None) -> dict:
    """Train a tracker and a full-variant layout run the same PPO iterations each (default: twice
    :func:`warm_iterations`); their steady rates and the layout hook's seconds per part."""
    from inferact.layout import dual
    from inferact.track import tracker

    lcfg0 = _layout_config(motion, preset, backend, 1)
    start = warm_iterations(lcfg0)
    iterations = iterations or 2 * start
    if iterations < start + 2 * lcfg0.ppo.log_interval:
        raise ValueError(f"{iterations} iterations leave nothing to time after the warm-up ({start}); use >= {start + 2 * lcfg0.ppo.log_interval}")
    out = {}
    with tempfile.TemporaryDirectory(prefix="inferact-bench-layout-") as tmp:
        tcfg = _tracker_config(motion, preset, backend, iterations)
        t0 = time.perf_counter()
        tracker.train_tracker(tracker.setup(tcfg), Path(tmp) / "track", progress=False)
        out["tracker"] = {**train_rate(Path(tmp) / "track" / "metrics.jsonl", start), "wall_s": time.perf_counter() - t0}
        lcfg = _layout_config(motion, preset, backend, iterations)
        calls: dict[str, list] = {}
        t0 = time.perf_counter()
        dual.train_layout(dual.setup(lcfg), Path(tmp) / "layout", progress=False, hook_seconds=calls)
        rate = train_rate(Path(tmp) / "layout" / "metrics.jsonl", start)
        out["layout"] = {**rate, "wall_s": time.perf_counter() - t0, "hold_steps": lcfg.hold_steps,
                         "frame_value_interval": lcfg.frame_value_interval,
                         "hook": hook_breakdown(calls, *rate["timed_iterations"])}
    t, lay = out["tracker"]["samples_per_s"], out["layout"]["samples_per_s"]
    hook_s = sum(p["seconds"] for p in out["layout"]["hook"].values())
    # the layout run's timed seconds beyond the tracker's, and the part of them its hook accounts for
    extra_s = out["layout"]["timed_seconds"] - out["tracker"]["timed_seconds"] * out["layout"]["timed_env_steps"] / out["tracker"]["timed_env_steps"]
    return {"motion": motion, "preset": preset, "backend": backend, "iterations": iterations, "warm_iterations": start,
            "batch_size": tcfg.ppo.batch_size, "num_envs": tcfg.ppo.num_envs, **out,
            "layout_over_tracker": lay / t, "layout_shortfall": 1.0 - lay / t,
            "extra_seconds": round(extra_s, 3), "extra_seconds_in_hook": round(hook_s, 3)}
