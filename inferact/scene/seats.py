"""Where on a seat a sitter rests: the seat's front edge and the point behind it where the pelvis goes.

A seat is sat on from its front edge, the +y side: on a chair or sofa the side away from its backrest; on a
backless object (a table, stool, crate) the side the pose prior's heading term turns towards the sitter's knees,
since it aligns the object's +y with the pelvis heading. ``support_center`` is the middle of the seat surface,
which on a deep seat (a 0.7 m sofa cushion, a 0.6 m coffee table) lies far behind where a person who sits down
and stands up again rests: the pelvis then sits deep, the lower legs hang against the seat's solid face, and
there is no room to bring the feet under the body to rise. :func:`rest_point` is the middle of the seat's front
``seat_depth`` metres instead (the support centre itself on a seat no deeper than that, and on beds, which are
lain on, not sat on from an edge).
"""

from __future__ import annotations

import numpy as np

from inferact.scene.types import ObjectSpec

LAIN_ON = ("bed",)
"""Categories whose pelvis prior stays at the support centre whatever ``seat_depth``: a lying pelvis rests
in the middle of a bed, not behind one of its edges."""


def support_top_boxes(spec: ObjectSpec, tol: float) -> list:
    """The proxy boxes whose top lies within ``tol`` metres of the object's support height."""
    return [b for b in spec.boxes if abs(b.center[2] + b.half_size[2] - spec.support_height) < tol]


def seat_front(spec: ObjectSpec) -> tuple[float, float] | None:
    """(front edge y in the object's frame, the seat box's underside height), or None when no box's top is the
    support height. The seat box is the one whose top is the support height and reaches furthest to the front;
    below its underside the feet may pass (a chair's thin slab: 0.43 m; a sofa's cushion block: 0.08 m)."""
    seat = support_top_boxes(spec, 1e-6)
    if not seat:
        return None
    box = max(seat, key=lambda b: b.center[1] + b.half_size[1])
    return float(box.center[1] + box.half_size[1]), float(box.center[2] - box.half_size[2])


def rest_point(spec: ObjectSpec, seat_depth: float | None, beds: bool = False) -> tuple[float, float]:
    """Object-frame (x, y) where a sitter's pelvis rests: on a seat deeper than ``seat_depth`` (any object but a
    bed, or a bed too with ``beds``: sat on from its edge), the middle of its front ``seat_depth`` metres; otherwise
    (or with ``seat_depth`` None) ``spec.support_center``."""
    cx, cy = spec.support_center
    if seat_depth is None or (spec.category in LAIN_ON and not beds):
        return float(cx), float(cy)
    front = seat_front(spec)
    if front is None:
        return float(cx), float(cy)
    return float(cx), float(max(cy, front[0] - seat_depth / 2))


def rest_points(objects, seat_depth: float | None, beds: bool = False) -> np.ndarray:
    """(N, 2) :func:`rest_point` of each object."""
    return np.asarray([rest_point(o, seat_depth, beds) for o in objects], np.float32).reshape(-1, 2)
