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

    from inferact.errors import InferactError
    from inferact.rl.tracker import MIN_SUPPORT_FRAMES, TrackConfig, load_motion_spec, support_frames
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.implied import implied_layout

    defaults = TrackConfig()
    motion = load_motion_spec(args.motion, defaults.fps, defaults.crop)
    kind, frames = support_frames(motion)
    if motion.layout or frames.sum() < MIN_SUPPORT_FRAMES:
        why = "has a ground-truth layout" if motion.layout else f"has {int(frames.sum())} supported frames (< {MIN_SUPPORT_FRAMES})"
        raise SystemExit(str(InferactError(f"{motion.name} {why}: the tracker implies no support for it; give a real sit or lie clip")))
    objects = builtin_objects()
    layout, support = implied_layout(motion, frames, kind, objects)  # what implied_clip_layout gives such a clip
    spec = {o.name: o for o in objects}[layout.slots[0].object]
    print(f"{motion.name}: {int(frames.sum())} {kind} frames of {motion.num_frames}; implied support "
          f"{support.support_height:.3f} m high; the tracker's {spec.name}: {spec.support_height:.3f} m "
          f"({spec.support_height - support.support_height:+.3f} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
