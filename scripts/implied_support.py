#!/usr/bin/env python3
"""The support a real clip implies (seat or bed height under its contact frames) against the object the tracker gives it.

The tracker picks the catalogue object whose support height is closest to the one the clip's
pelvis implies (``inferact.scene.implied``); this prints both, so a support that sits lower or higher
than the person's shows before any training:

    python scripts/implied_support.py --motion ../shared/data/motions/lie_down.npy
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

    from inferact.rl.tracker import implied_clip_layout, load_motion_spec, support_frames
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.implied import implied_support

    motion = load_motion_spec(args.motion, 30.0, "auto")
    objects = tuple(builtin_objects())
    kind, frames = support_frames(motion)
    support = implied_support(motion, frames, kind)
    (slot,) = implied_clip_layout(motion, objects).slots
    spec = {o.name: o for o in objects}[slot.object]
    print(f"{motion.name}: {int(frames.sum())} {kind} frames of {motion.num_frames}; implied support "
          f"{support.support_height:.3f} m high; the tracker's {spec.name}: {spec.support_height:.3f} m "
          f"({spec.support_height - support.support_height:+.3f} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
