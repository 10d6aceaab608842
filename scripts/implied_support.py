#!/usr/bin/env python3
"""The support a real clip implies (seat or bed height under its contact frames) against the object the tracker gives it.

The tracker picks the catalogue object whose support height is closest to the one the clip's
pelvis implies (``inferact.scene.implied``); this prints both, so a support that sits lower or higher
than the person's shows before any training:

    python scripts/implied_support.py --motion ../shared/data/motions/lie_down.npy

It also prints the support each supported pose of the clip implies on its own (a lying clip sits
on the edge before it stands up), and, over the tracker's support frames, the lowest point of each
body part (the median over those frames of its covering spheres' lowest point): on one flat support
the parts that rest on it are level, so a spread between them is a pose that no flat top fits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", required=True, help="a clip file, as for track train (cropped as the tracker crops it)")
    args = parser.parse_args(argv)

    from inferact.errors import InferactError
    from inferact.rl.tracker import MIN_SUPPORT_FRAMES, TrackConfig, load_motion_spec, pose_support_frames, support_frames
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.implied import implied_layout, implied_support

    defaults = TrackConfig()
    motion = load_motion_spec(args.motion, defaults.fps, defaults.crop)
    by_kind = pose_support_frames(motion)
    kind, frames = support_frames(motion, by_kind)
    if motion.layout or frames.sum() < MIN_SUPPORT_FRAMES:
        why = "has a ground-truth layout" if motion.layout else f"has {int(frames.sum())} supported frames (< {MIN_SUPPORT_FRAMES})"
        raise SystemExit(str(InferactError(f"{motion.name} {why}: the tracker implies no support for it; give a real sit or lie clip")))
    objects = builtin_objects()
    layout, support = implied_layout(motion, frames, kind, objects)  # what implied_clip_layout gives such a clip
    spec = {o.name: o for o in objects}[layout.slots[0].object]
    print(f"{motion.name}: {int(frames.sum())} {kind} frames of {motion.num_frames}; implied support "
          f"{support.support_height:.3f} m high; the tracker's {spec.name}: {spec.support_height:.3f} m "
          f"({spec.support_height - support.support_height:+.3f} m)")
    for pose, mask in by_kind.items():
        if mask.sum() >= MIN_SUPPORT_FRAMES:
            print(f"  {pose} frames {frame_runs(mask)}: implied support {implied_support(motion, mask, pose).support_height:.3f} m")
    print(f"  lowest point of each body part over the {kind} frames (m; the {spec.name} top is {spec.support_height:.3f}):")
    for part, z in sorted(lowest_points(motion, frames).items(), key=lambda item: item[1]):
        print(f"    {part:<16} {z:.3f}")
    return 0


def frame_runs(mask) -> str:
    """'83-92, 94-453': the runs of consecutive true frames."""
    import numpy as np

    idx = np.flatnonzero(mask)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    return ", ".join(f"{r[0]}-{r[-1]}" for r in runs)


def lowest_points(motion, frames) -> dict:
    """{geom name: median over ``frames`` of the lowest point of the spheres covering that geom}."""
    import numpy as np

    from inferact.character import skeleton as sk
    from inferact.scene.reference_clearance import character_spheres, sphere_geoms

    centres, radii = character_spheres(motion.qpos[np.asarray(frames, bool)])
    bottom = np.median(centres[..., 2] - radii, axis=0)  # (S,)
    owner = sphere_geoms()
    return {name: float(bottom[owner == i].min()) for i, name in enumerate(sk.GEOM_NAMES)}


if __name__ == "__main__":
    raise SystemExit(main())
