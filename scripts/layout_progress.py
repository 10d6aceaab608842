#!/usr/bin/env python3
"""How a layout run's generator moved, window by window, against the support the clip implies.

A diagnostic, never an input of the method: the clip's implied support (the seat or bed under its
contact frames, :func:`inferact.track.tracker.implied_clip_layout`, what the tracker is given) is only
used here to say how far the generator's most probable object stands from it:

    python scripts/layout_progress.py runs/table1/inferact/armchair/s0 [--every 10]

Per printed window: env steps, minutes, the most probable object and its probability, its support
height against the implied one, the distance from its support point (at its placement mean) to the
implied support point, its heading error, the window's exploring tracking score, contact rate and
generator return; with ``--objects K`` (runs whose windows record per-object returns) also the K objects with the
best mean gated tracking return over the windows since the previous printed one (envs that drew them in
brackets); then the frame value network's contact fraction over time and the final pose priors.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _support_point(spec, placement) -> np.ndarray:
    c, s = math.cos(placement[2]), math.sin(placement[2])
    sx, sy = spec.support_center
    return np.array([placement[0] + c * sx - s * sy, placement[1] + s * sx + c * sy])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="a layout run folder (metrics.jsonl, config.json)")
    p.add_argument("--every", type=int, default=10, help="print every N-th window (default 10; the last always)")
    p.add_argument("--objects", type=int, default=0, metavar="K",
                   help="also print the K objects with the best mean tracking return per printed block (default 0)")
    p.add_argument("--min-draws", type=int, default=8,
                   help="--objects: leave out objects drawn by fewer envs in the block (default 8)")
    args = p.parse_args(argv)
    from inferact.errors import InferactError

    try:
        return _report(Path(args.run), max(1, args.every), max(0, args.objects), max(1, args.min_draws))
    except InferactError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _best_objects(block: list[dict], name: str, k: int, min_draws: int) -> str:
    """The ``k`` objects with the best draw-weighted mean gated tracking return over ``block``'s windows."""
    total, draws = {}, {}
    for w in block:
        counts = w.get("object_windows", {}).get(name, {})
        for obj, r in w.get("object_track_return", {}).get(name, {}).items():
            total[obj] = total.get(obj, 0.0) + r * counts.get(obj, 0.0)
            draws[obj] = draws.get(obj, 0.0) + counts.get(obj, 0.0)
    means = sorted(((total[o] / draws[o], o) for o in total if draws[o] >= min_draws), reverse=True)[:k]
    return "  best: " + ", ".join(f"{o} {r:.3f} ({draws[o]:.0f})" for r, o in means) if means else "  best: -"


def _report(run: Path, every: int, n_objects: int = 0, min_draws: int = 8) -> int:
    from inferact.errors import InferactError
    from inferact.track.tracker import implied_clip_layout, load_motion_spec
    from inferact.scene.catalogue import load_objects

    if not (run / "metrics.jsonl").is_file() or not (run / "config.json").is_file():
        raise InferactError(f"{run} has no metrics.jsonl / config.json; pass a layout run folder")
    config = json.loads((run / "config.json").read_text())
    if "generator" not in config:
        raise InferactError(f"{run} is not a layout run (its config has no generator)")
    objects = load_objects(config.get("objects", "builtin"))
    by_name = {o.name: o for o in objects}
    motion = load_motion_spec(config["motions"][0], config.get("fps", 30.0), config.get("crop", "auto"))
    implied = implied_clip_layout(motion, objects)
    if not implied.slots:
        raise InferactError(f"{motion.name} implies no support; nothing to compare the generator with")
    ref = implied.slots[0]
    ref_spec, ref_q = by_name[ref.object], (ref.placement.x, ref.placement.y, ref.placement.yaw)
    ref_point = _support_point(ref_spec, ref_q)
    print(f"{motion.name}: implied {ref.object} (support {ref_spec.support_height:.2f} m) at "
          f"({ref_q[0]:.2f}, {ref_q[1]:.2f}, yaw {ref_q[2]:.2f}); support point ({ref_point[0]:.2f}, {ref_point[1]:.2f})")
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    windows = [r for r in records if r.get("kind") == "window"]
    name = motion.name
    print(f"{len(windows)} windows")
    print(f"{'env steps':>10} {'min':>6} {'top object':18} {'p':>5} {'h (m)':>6} {'d (m)':>6} {'dyaw':>5} "
          f"{'track':>6} {'contact':>7} {'R':>6}")
    block = []
    for i, w in enumerate(windows):
        block.append(w)
        if i % every and i != len(windows) - 1:
            continue
        obj, q = w["top_object"][name], w["top_placement"][name]
        spec = by_name[obj]
        d = float(np.linalg.norm(_support_point(spec, q) - ref_point))
        dyaw = abs((q[2] - ref_q[2] + math.pi) % (2 * math.pi) - math.pi)
        score = w.get("window_tracking_score", w.get("tracking_score"))[name]
        print(f"{w['env_steps']:>10} {w['train_seconds'] / 60:6.1f} {obj:18} {w['top_object_prob'][name]:5.2f} "
              f"{spec.support_height:6.2f} {d:6.2f} {dyaw:5.2f} {score:6.3f} {w['contact_rate'][name]:7.3f} "
              f"{w['generator_return'][name]:6.3f}")
        if n_objects:
            print(_best_objects(block, name, n_objects, min_draws))
        block = []
    fv = [r for r in records if r.get("kind") == "frame_value"]
    if fv:
        picks = fv[:: max(1, len(fv) // 8)] + ([fv[-1]] if len(fv) > 1 else [])
        print("frame value contact fraction (iteration: share of frames labelled contact): "
              + ", ".join(f"{r['iteration']}: {r['frame_value/contact_fraction']:.2f}" for r in picks))
    evals = [r for r in records if r.get("kind") == "eval"]
    if evals:
        print("curve points (env steps: deterministic tracking / success of the most probable layout): "
              + ", ".join(f"{r['env_steps']}: {r['tracking_score'][name]:.3f} / {r['success'][name]:.2f}" for r in evals
                          if name in r.get("tracking_score", {})))
    gen_path = run / "generator.json"
    if gen_path.is_file():
        for m in json.loads(gen_path.read_text())["motions"]:
            for c in m["pose_priors"]["centres"]:
                print(f"pose prior ({c[0]:.2f}, {c[1]:.2f}, heading {c[2]:.2f}): "
                      f"{np.linalg.norm(np.asarray(c[:2]) - ref_point):.2f} m from the implied support point")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
