#!/usr/bin/env python3
"""Does a layout hold the character up by being inside it? Reference-PD holds from reference-state starts.

MuJoCo's contacts are soft: a body started inside a box (a reference-state start whose pose overlaps an object)
is pushed out over several steps, or held where it is when the push balances its weight. This starts the
character at chosen frames of a clip in the reference pose, with a layout's objects as static colliders, drives
every joint's PD target to the reference pose (the reference-PD controller, no learning), and prints per start:
the deepest humanoid-object penetration at the start and after each printed step, the pelvis height against
the reference's, and which humanoid geom is deepest. A seat that supports the pose shows millimetres of
penetration and the reference's pelvis height; an object that the pose only fits by overlapping shows
centimetres that persist.

    python scripts/penetration_probe.py --motion ../shared/data/motions/chair_mo.npy --layout L.json --frames 100 300
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def build(layout, objects):
    """(model, data, humanoid geom ids, object geom ids): the humanoid with each object box as a collider."""
    import mujoco

    from inferact.character import skeleton as sk
    from inferact.character.mjcf import world_xml
    from inferact.scene.placement import static_object_xml
    from inferact.sim.config import EnvConfig

    by_name = {o.name: o for o in objects}
    bodies, pairs = [], []
    for i, s in enumerate(layout.slots):
        if s.object is None:
            continue
        xml = static_object_xml(by_name[s.object], s.placement, f"obj{i}")
        bodies.append(xml)
        for n in range(xml.count("<geom")):
            pairs += [(f"obj{i}_box{n}", g) for g in sk.GEOM_NAMES]
    model = mujoco.MjModel.from_xml_string(world_xml("\n".join(bodies), pairs, EnvConfig().physics))
    gid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    humanoid = {gid(n): n for n in sk.GEOM_NAMES}
    obj = {g for g in range(model.ngeom) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("obj")}
    return model, mujoco.MjData(model), humanoid, obj


def deepest(model, data, humanoid, obj):
    """(penetration depth >= 0 in metres, humanoid geom name) of the deepest humanoid-object contact."""
    best, name = 0.0, "-"
    for c in data.contact[:data.ncon]:
        g = c.geom1 if c.geom1 in humanoid else c.geom2
        other = c.geom2 if g == c.geom1 else c.geom1
        if g in humanoid and other in obj and -c.dist > best:
            best, name = float(-c.dist), humanoid[g]
    return best, name


def main() -> int:
    import mujoco

    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.layout_io import load_layout
    from inferact.sim.config import EnvConfig
    from inferact.track.tracker import TrackConfig, load_motion_spec

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--motion", required=True, help="a clip (.npy) or procedural spec")
    ap.add_argument("--layout", required=True, help="a layout JSON")
    ap.add_argument("--crop", choices=("auto", "none"), default="auto", help="auto: the clip's interaction window")
    ap.add_argument("--frames", type=int, nargs="+", required=True, help="reference frames to start from")
    ap.add_argument("--steps", type=int, default=30, help="control steps to hold (default 30, one second)")
    ap.add_argument("--every", type=int, default=5, help="print every N-th control step")
    args = ap.parse_args()

    objects = builtin_objects()
    motion = load_motion_spec(args.motion, TrackConfig().fps, args.crop)
    layout = load_layout(args.layout, objects)
    model, data, humanoid, obj = build(layout, objects)
    substeps = EnvConfig().substeps
    print(f"{motion.name}: {motion.num_frames} frames; {', '.join(f'{s.object} at ({s.placement.x:.2f}, {s.placement.y:.2f}, yaw {s.placement.yaw:.2f})' for s in layout.slots)}")
    for f0 in args.frames:
        if not 0 <= f0 < motion.num_frames - 1:
            print(f"frame {f0}: outside the clip (0..{motion.num_frames - 2})")
            continue
        mujoco.mj_resetData(model, data)
        data.qpos[:] = motion.qpos[f0]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        pen, geom = deepest(model, data, humanoid, obj)
        rows = [f"  start frame {f0}: penetration {pen * 100:5.1f} cm ({geom}), pelvis z {data.qpos[2]:.3f} (ref {motion.qpos[f0, 2]:.3f})"]
        for k in range(1, args.steps + 1):
            f = min(f0 + k, motion.num_frames - 1)
            data.ctrl[:] = motion.qpos[f, 7:]
            worst, wname = 0.0, "-"
            for _ in range(substeps):
                mujoco.mj_step(model, data)
                p, n = deepest(model, data, humanoid, obj)
                if p > worst:
                    worst, wname = p, n
            if k % args.every == 0 or k == args.steps:
                rows.append(f"    step {k:3d}: deepest {worst * 100:5.1f} cm ({wname}), pelvis z {data.qpos[2]:.3f} (ref {motion.qpos[f, 2]:.3f})")
        print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
