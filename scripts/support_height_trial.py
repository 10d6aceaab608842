#!/usr/bin/env python3
"""Run an ``inferact`` command with one catalogue object's support height changed: does a support at
the wrong height limit tracking?

A diagnostic, not a result of the catalogue: the object's boxes are scaled in z so that its support
surface sits at ``--height`` (a bare mattress: one slab, so only its height changes), everything else
in the catalogue stays, and the run folder gets ``support_override.json`` saying so. The tracker's
implied layout then places the altered object as it would the original:

    python scripts/support_height_trial.py --object mattress_floor --height 0.24 -- \\
        track train --motion ../shared/data/motions/lie_down.npy --preset cpu --minutes 45 --out runs/cpu/lie_down_bed024

The same wrapper must run the run's later commands (``-- track eval RUN``), or they see the original object;
a command that starts with a ``.py`` file runs that script instead of ``inferact``:

    python scripts/support_height_trial.py --object mattress_floor --height 0.24 -- \
        scripts/rollout_profile.py runs/cpu/lie_down_bed024 --steps 0 --starts 14 15 16
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def with_support_height(spec, height: float):
    """``spec`` with every box scaled in z so its support surface is at ``height`` metres."""
    from inferact.scene.builtin_furniture import _render
    from inferact.scene.types import Box

    k = height / spec.support_height
    boxes = tuple(Box((b.center[0], b.center[1], b.center[2] * k), (b.half_size[0], b.half_size[1], b.half_size[2] * k))
                  for b in spec.boxes)
    return dataclasses.replace(spec, boxes=boxes, support_height=float(height), mesh_factory=_render(boxes))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--") if "--" in argv else len(argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], usage="%(prog)s --object NAME --height M -- COMMAND...")
    parser.add_argument("--object", required=True, help="catalogue object name, e.g. mattress_floor")
    parser.add_argument("--height", type=float, required=True, help="its new support height, metres (0.05-1.5)")
    args = parser.parse_args(argv[:split])
    command = argv[split + 1:]
    if not command:
        parser.error("give the inferact command after --, e.g. -- track train --motion ... --out RUN")
    if not 0.05 <= args.height <= 1.5:
        parser.error(f"--height {args.height} is outside 0.05-1.5 m; give a support height in metres")

    from inferact.errors import InferactError
    from inferact.scene import builtin_furniture, catalogue
    from inferact.scene.catalogue import get_object

    try:
        original = get_object(args.object)
    except InferactError as exc:
        parser.error(str(exc))
    build_all = builtin_furniture.build_all

    def patched():
        return tuple(with_support_height(o, args.height) if o.name == args.object else o for o in build_all())

    builtin_furniture.build_all = patched
    catalogue.builtin_objects.cache_clear()
    try:
        if command[0].endswith(".py"):
            import runpy

            sys.argv = command
            try:
                runpy.run_path(command[0], run_name="__main__")
            except SystemExit as exc:
                return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            return 0
        from inferact.cli import main as inferact_main

        return inferact_main(command)
    finally:  # an interrupted run is still marked as altered
        out = Path(command[command.index("--out") + 1]) if "--out" in command[:-1] else None
        if out is not None and out.is_dir():
            (out / "support_override.json").write_text(json.dumps(
                {"object": args.object, "support_height": args.height, "catalogue_support_height": original.support_height,
                 "command": ["python", "scripts/support_height_trial.py", *argv]}, indent=2) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
