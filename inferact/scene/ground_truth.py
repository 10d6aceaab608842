"""Layouts from a motion's ground-truth supports (procedural clips carry them).

Lives in ``scene`` rather than ``viz`` so that training and evaluation get it without
importing the rendering and recording stack (rerun, ffmpeg), which the GPU machine lacks.
"""

from __future__ import annotations

from typing import Iterable

from inferact.motion.motion import GroundTruthObject, Motion
from inferact.scene.types import CATEGORIES, Box, Layout, ObjectSpec, Placement, Slot


def ground_truth_box(gt: GroundTruthObject, name: str) -> ObjectSpec:
    """A single box of the ground-truth size whose top is the support surface."""
    w, d, _ = gt.size
    h = gt.support_height
    category = gt.category if gt.category in CATEGORIES else "other"
    return ObjectSpec(name=name, category=category, boxes=(Box((0.0, 0.0, h / 2), (w / 2, d / 2, h / 2)),),
                      support_height=h, source="ground_truth")


def layout_from_ground_truth(
    motion: Motion,
    objects: Iterable[ObjectSpec] | None = None,
    max_support_error: float = 0.05,
) -> tuple[Layout, dict[str, ObjectSpec]]:
    """Turn a motion's ground-truth supports into a layout.

    Each support becomes the object of its category (``objects``, default the
    built-in catalogue) whose support height is closest, placed at the ground
    truth's position and yaw; when no object of that category is within
    ``max_support_error`` of the height, a box of the ground-truth size is used
    so the preview never shows the body floating above or sunk into a seat.
    Returns the layout and the specs of every object it names.
    """
    if objects is None:
        from inferact.scene.catalogue import builtin_objects

        objects = builtin_objects()
    candidates = tuple(objects)
    slots, table = [], {}
    for i, gt in enumerate(motion.layout):
        category = "other" if gt.category == "box" else gt.category  # the catalogue files crates under "other"
        same = [o for o in candidates if o.category == category]
        best = min(same, key=lambda o: abs(o.support_height - gt.support_height), default=None)
        if best is None or abs(best.support_height - gt.support_height) > max_support_error:
            best = ground_truth_box(gt, f"gt_{gt.category}_{i}")
        table[best.name] = best
        slots.append(Slot(best.name, Placement(float(gt.x), float(gt.y), float(gt.yaw))))
    return Layout(tuple(slots)), table
