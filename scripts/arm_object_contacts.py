#!/usr/bin/env python3
"""Which of the reference body's geoms touch a layout's object, and in how many frames of the clip.

Written when the simulator paired only 12 of the humanoid's 18 geoms with the object slots (clavicles, upper
and lower arms passed through armrests); ``env.object_contact_geoms`` now pairs all 18 by default, and geoms
left out of it are still marked (``*``) and summarised. It shows where a layout supports a pose (the pelvis
and thighs on a seat) and where it is only touched (hands or arms on a table top). This puts every
reference frame of a clip into MuJoCo (``mj_kinematics``), places the clip's object as a static box
union, and measures each humanoid geom's signed distance to it (``mj_geomDistance`` against every box
of the object). It counts the frames where each geom is inside or touching the object (distance < 0:
a contact the physics would act on, had the pair existed) and where it comes within ``--near`` metres:

    python scripts/arm_object_contacts.py --motion ../shared/data/motions/armchair.npy

Two layouts are measured per clip: the object the tracker implies for it
(``inferact.track.tracker.implied_clip_layout``) and, with ``--summon-layout``, another layout file
(e.g. SUMMON's ``results/summon_real_clips/<clip>/layout.json``). ``--crop auto`` (the tracker's default)
counts the frames of the clip's interaction window and implies the object from that window, as the
``cpu`` preset's runs do; ``--crop none`` uses the whole clip, as ``--preset paper`` does. The clip is
read in place; nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

EXCLUDED_HELP = "the humanoid geoms without object pairs in the default env.object_contact_geoms"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", required=True, nargs="+", help="one or more real sit / lie clip files (.npy)")
    parser.add_argument("--summon-layout", nargs="*", default=[], metavar="LAYOUT",
                        help="a layout JSON per --motion, in the same order, measured beside the implied object "
                             "(e.g. results/summon_real_clips/armchair/layout.json)")
    parser.add_argument("--crop", choices=("auto", "none"), default="auto",
                        help="auto: the clip's interaction window (the tracker's default, cpu preset); none: the whole clip")
    parser.add_argument("--near", type=float, default=0.02, help="also count frames within this distance (metres, default 0.02)")
    args = parser.parse_args(argv)
    if args.summon_layout and len(args.summon_layout) != len(args.motion):
        parser.error(f"give one --summon-layout per --motion ({len(args.motion)}), got {len(args.summon_layout)}")
    if not args.near > 0:
        parser.error("--near must be > 0")

    from inferact.errors import InferactError

    try:
        for k, clip in enumerate(args.motion):
            report(clip, args.summon_layout[k] if args.summon_layout else None, args.crop, args.near)
    except InferactError as exc:
        raise SystemExit(f"error: {exc}") from None
    return 0


def report(clip: str, summon_layout: str | None, crop: str, near: float) -> None:
    """Print the per-geom frame counts of one clip against its implied object and ``summon_layout``."""
    import numpy as np

    from inferact.character import skeleton as sk
    from inferact.errors import InferactError
    from inferact.track.tracker import TrackConfig, implied_clip_layout, load_motion_spec
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.layout_io import load_layout
    from inferact.sim.config import DEFAULT_OBJECT_CONTACT_GEOMS

    if not Path(clip).is_file():
        raise InferactError(f"no clip at {clip}; give a .npy motion file (e.g. ../shared/data/motions/armchair.npy)")
    fps = TrackConfig().fps
    objects = builtin_objects()
    motion = load_motion_spec(clip, fps, crop)
    if motion.layout:
        raise InferactError(f"{clip} carries a ground-truth layout; give a real sit / lie clip")
    layouts = [("implied", implied_clip_layout(motion, objects))]
    if summon_layout is not None:
        layouts.append((f"layout {summon_layout}", load_layout(summon_layout, objects)))
    excluded = [g for g in sk.GEOM_NAMES if g not in DEFAULT_OBJECT_CONTACT_GEOMS]
    print(f"{motion.name} ({'interaction window' if crop == 'auto' else 'whole clip'}): {motion.num_frames} reference frames")
    for label, layout in layouts:
        if not layout.slots:
            print(f"  {label}: no object")
            continue
        what = ", ".join(f"{s.object} at ({s.placement.x:.2f}, {s.placement.y:.2f}, yaw {s.placement.yaw:.2f})" for s in layout.slots)
        dist = geom_object_distances(motion.qpos, layout, objects, near)  # (F, G)
        inside, close = dist < 0.0, dist < near
        print(f"  {label}: {what}")
        print(f"    {'geom':<16} {'< 0 m':>7} {f'< {near:g} m':>8}   (frames){'  unpaired' if excluded else ''}")
        for g, name in enumerate(sk.GEOM_NAMES):
            if inside[:, g].any() or close[:, g].any() or name in excluded:
                print(f"    {name:<16} {int(inside[:, g].sum()):7d} {int(close[:, g].sum()):8d}{'  *' if name in excluded else ''}")
        print(f"    any geom: < 0 m in {int(inside.any(1).sum())} frames, < {near:g} m in {int(close.any(1).sum())}")
        if excluded:  # geoms without object pairs (env.object_contact_geoms): contacts the physics never makes
            ex = np.array([sk.GEOM_NAMES.index(n) for n in excluded], dtype=int)
            paired = np.array([sk.GEOM_NAMES.index(n) for n in DEFAULT_OBJECT_CONTACT_GEOMS], dtype=int)
            for mask, word in ((inside, "< 0 m"), (close, f"< {near:g} m")):
                any_ex, any_pa = mask[:, ex].any(1), mask[:, paired].any(1)
                print(f"    {word}: any of the {len(ex)} unpaired geoms in {int(any_ex.sum())} frames, any of the {len(paired)} "
                      f"paired in {int(any_pa.sum())}; unpaired only (no paired geom) in {int((any_ex & ~any_pa).sum())}")


def geom_object_distances(qpos, layout, objects, distmax: float):
    """(frames, 18): each humanoid geom's smallest signed distance to the layout's boxes (clipped at ``distmax``)."""
    import mujoco
    import numpy as np

    from inferact.character import skeleton as sk
    from inferact.character.mjcf import world_xml
    from inferact.scene.placement import static_object_xml

    by_name = {o.name: o for o in objects}
    xml = world_xml("\n".join(static_object_xml(by_name[s.object], s.placement, f"obj{i}")
                              for i, s in enumerate(layout.slots) if s.object is not None))
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    gid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    humanoid = [gid(n) for n in sk.GEOM_NAMES]
    boxes = [g for g in range(model.ngeom) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("obj")]
    out = np.full((len(qpos), len(humanoid)), distmax)
    for f, q in enumerate(np.asarray(qpos, np.float64)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for j, g in enumerate(humanoid):
            out[f, j] = min(mujoco.mj_geomDistance(model, data, g, b, distmax, None) for b in boxes)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
