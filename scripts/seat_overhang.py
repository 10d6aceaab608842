#!/usr/bin/env python3
"""Where a clip's reference pelvis and feet are, in a placed seat's own frame: how much seat lies in front of the
sitter, and whether the feet can reach under it while the motion rises.

A seat's front is its +y side (the backrest is at -y, ``inferact.scene.builtin_furniture``). For each layout
given, over the clip's frames (cropped as the tracker crops it), this prints every few frames the reference
pelvis's and feet's position along the seat's depth, measured from the front edge of its topmost box that
reaches the seat height (positive: in front of the edge), their height, and the height of the object's lowest
seat box's underside (below it the feet can pass). Example (the armchair Ours cell's sofa
against SUMMON's chair):

    python scripts/seat_overhang.py --motion ../shared/data/motions/armchair.npy \\
        results/table1_cpu/armchair/inferact/s0/layout.json results/table1_cpu/armchair/summon/s0/layout.json \\
        --frames 300 412 --every 8
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", required=True, help="a clip file, as for track train (cropped as the tracker crops it)")
    parser.add_argument("layouts", nargs="+", help="layout.json files of one object each (e.g. published cells')")
    parser.add_argument("--frames", type=int, nargs=2, metavar=("FIRST", "LAST"), help="frame range (default: all)")
    parser.add_argument("--every", type=int, default=10, help="print every this many frames (default 10)")
    args = parser.parse_args(argv)
    if args.every < 1:
        parser.error("--every must be >= 1")

    import numpy as np

    from inferact.character import skeleton as sk
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.layout_io import load_layout
    from inferact.scene.reference_clearance import character_spheres, sphere_geoms
    from inferact.scene.seats import seat_front
    from inferact.track.tracker import TrackConfig, load_motion_spec

    defaults = TrackConfig()
    motion = load_motion_spec(args.motion, defaults.fps, defaults.crop)
    first, last = args.frames if args.frames else (0, motion.num_frames - 1)
    last = min(last, motion.num_frames - 1)
    if not 0 <= first <= last:
        parser.error(f"--frames must lie in 0..{motion.num_frames - 1} with FIRST <= LAST")
    centres, _ = character_spheres(motion.qpos[first:last + 1])
    owner = sphere_geoms()
    parts = ["pelvis", "right_foot", "left_foot"]
    objects = {o.name: o for o in builtin_objects()}
    for path in args.layouts:
        layout = load_layout(path, tuple(objects.values()))
        slot = layout.slots[0]
        spec, q = objects[slot.object], slot.placement
        seat = seat_front(spec)
        if seat is None:
            parser.error(f"{spec.name} has no box whose top is its support height {spec.support_height:.3f} m")
        front, under = seat
        c, s = np.cos(q.yaw), np.sin(q.yaw)
        print(f"{path}: {spec.name} (seat {spec.support_height:.2f} m) at ({q.x:.2f}, {q.y:.2f}, yaw {q.yaw:.2f}); "
              f"seat front edge at y = {front:+.2f} m of its frame, the seat box's underside {under:.2f} m above the floor")
        print(f"  frame   " + "  ".join(f"{p:>22}" for p in parts) + "   (metres in front of the edge, height)")
        for k in range(0, last - first + 1, args.every):
            cells = []
            for name in parts:
                mine = centres[k][owner == sk.GEOM_NAMES.index(name)]
                xy = mine[:, :2].mean(axis=0) - (q.x, q.y)
                local_y = -s * xy[0] + c * xy[1]  # the world offset in the object's frame (rotation by -yaw)
                cells.append(f"{local_y - front:+6.2f} m, z {mine[:, 2].mean():.2f}")
            print(f"  {first + k:5d}   " + "  ".join(f"{t:>22}" for t in cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
