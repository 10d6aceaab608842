"""``inferact baseline summon``: the kinematic SUMMON baseline on one motion.

``summon-suite`` (:mod:`baselines.summon.suite`) runs it over the procedural suite or a folder of
clips; ``summon-physics`` (:mod:`baselines.summon.physics`) trains the imitation controller with
SUMMON's layout fixed.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

from inferact.errors import InferactError
from inferact.scene.types import CATEGORIES


def register(subparsers) -> None:
    group = subparsers.add_parser("baseline", help="baselines compared in Table 1 (SUMMON)")
    sub = group.add_subparsers(dest="baseline_command", metavar="BASELINE", required=True)
    p = sub.add_parser("summon", help="SUMMON's kinematic object placement from contact points")
    p.add_argument("--motion", required=True, help="motion file (.npy SkeletonMotion or inferact .npz)")
    p.add_argument("--objects", default="builtin", help="candidate objects: builtin or a folder of object JSONs / meshes")
    p.add_argument("--category", choices=CATEGORIES, default=None, help="object class for every cluster (default: per contact cluster from its poses: seat or bed)")
    p.add_argument("--fps", type=float, default=30.0, help="resample the motion to this rate (default 30)")
    p.add_argument("--crop", choices=("auto",), default=None, help="crop a .npy clip to its detected sit/lie window")
    p.add_argument("--out", required=True, help="run folder for layout.json, summon.json and top_view.png")
    p.set_defaults(func=run_summon_command)
    from baselines.summon import physics, suite

    suite.register(sub)
    physics.register(sub)


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def run_summon_command(args) -> int:
    from inferact.motion.load import load_motion
    from inferact.scene.catalogue import load_objects

    motion_path = Path(args.motion)
    if not motion_path.is_file():
        raise InferactError(f"motion file {motion_path} does not exist; pass a .npy or .npz motion")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InferactError(f"--out {out} is a file; pass a folder")
    objects = load_objects(args.objects)
    motion = load_motion(motion_path, fps=args.fps, crop=args.crop)

    from baselines.summon.body_geometry import motion_body_points
    from baselines.summon.render import render_top_view
    from baselines.summon.run import STATUS_OK, candidate_objects, run_summon

    started = time.perf_counter()
    result = run_summon(motion, objects, category=args.category)
    out.mkdir(parents=True, exist_ok=True)
    (out / "layout.json").write_text(json.dumps(result.layout_json(), indent=2) + "\n")
    record = result.to_json() | {"motion_file": str(motion_path), "objects": args.objects, "commit": _commit()}
    record["timings"]["wall_s"] = time.perf_counter() - started
    (out / "summon.json").write_text(json.dumps(record, indent=2) + "\n")
    body = motion_body_points(motion.qpos)
    title = f"SUMMON on {motion.name}: " + (
        f"{result.clusters[0].object}, non-collision {result.non_collision:.3f}" if result.status == STATUS_OK else "no contact found"
    )
    render_top_view(out / "top_view.png", body.points, result.contact_points, result.placed(candidate_objects(objects, args.category)), motion, title)
    if result.status == STATUS_OK:
        for c in result.clusters:
            print(f"cluster {c.cluster} ({c.object_class or 'any class'}, {c.interaction_s:.1f} s): {c.object} at "
                  f"x={c.x:.3f} y={c.y:.3f} yaw={c.yaw:.3f} (loss {c.loss:.4f})")
        for d in result.dropped_clusters:
            print(f"dropped a cluster of {d['num_points']} points ({d['interaction_s']:.2f} s of contact: no interaction)")
        capsules = "" if result.non_collision_capsules is None else f" (capsule surface: {result.non_collision_capsules:.3f})"
        print(f"non-collision {result.non_collision:.3f} on the {result.score_surface} body{capsules} -> "
              f"{'success' if result.success else 'failure'}")
    else:
        print(result.message)
    print(f"wrote {out / 'layout.json'}, {out / 'summon.json'}, {out / 'top_view.png'}")
    return 0
