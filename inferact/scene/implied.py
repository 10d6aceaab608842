"""The layout a motion implies: where its support must be, and the catalogue object that fits.

Used to give the tracker a correctly placed object for a real clip (issue 3's learning
targets) without hand-tuning per clip. A seat faces the way the person faces, under the pelvis;
of all chairs and of slides along that heading, the one whose boxes the sitting frames' body touches
without going into is taken (``fit_seat``: a person leaning back in a reclining armchair would
otherwise have the torso through a catalogue chair's upright back). A bed's top is the lying
frames' pelvis sphere bottom; it lies along the body, slid sideways where it would cut the legs of
the frames the person is not lying in (a catalogue bed is wider than the real one the person stood
or sat beside). Everything is derived from the motion's own frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.motion import Motion
from inferact.scene.reference_clearance import character_spheres, deepest_penetration
from inferact.scene.seats import support_top_boxes
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot


@dataclass(frozen=True)
class ImpliedSupport:
    """The support a motion needs during its contact frames."""

    kind: str
    """"sit" or "lie"."""
    support_height: float
    """Height of the support top (metres): the pelvis sphere's lowest point while supported."""
    x: float
    y: float
    """Pelvis position over the support (sit) or the body's midpoint (lie), metres."""
    heading: float
    """Sit: the direction the person faces; lie: the direction from pelvis to head (radians)."""


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _circular_mean(angles: np.ndarray) -> float:
    return float(np.arctan2(np.sin(angles).mean(), np.cos(angles).mean()))


def implied_support(motion: Motion, frames: np.ndarray, kind: str) -> ImpliedSupport:
    """Support geometry implied by the frames ``frames`` (bool mask) of a sit or lie motion."""
    frames = np.asarray(frames, bool)
    if not frames.any():
        raise InferactError(f"motion {motion.name!r} has no contact frames; cannot infer where its {kind} support is")
    rot = _quat_to_mat(motion.qpos[frames, 3:7])
    pelvis = motion.body_pos[frames, 0]
    sphere_centre = pelvis + rot @ np.array([0.0, 0.0, sk.PELVIS_GEOM_OFFSET_Z])
    height = float(np.median(sphere_centre[:, 2] - sk.PELVIS_RADIUS))
    if kind == "sit":
        forward = rot[:, :, 0]  # the humanoid faces its local +x
        heading = _circular_mean(np.arctan2(forward[:, 1], forward[:, 0]))
        x, y = np.median(sphere_centre[:, :2], axis=0)
    elif kind == "lie":
        head = motion.body_pos[frames, sk.BODY_NAMES.index("head")]
        feet = motion.body_pos[frames][:, [sk.BODY_NAMES.index("right_foot"), sk.BODY_NAMES.index("left_foot")]].mean(1)
        axis = head[:, :2] - pelvis[:, :2]
        heading = _circular_mean(np.arctan2(axis[:, 1], axis[:, 0]))
        x, y = np.median((head[:, :2] + feet[:, :2]) / 2, axis=0)
    else:
        raise InferactError(f"unknown support kind {kind!r}; use sit or lie")
    return ImpliedSupport(kind, height, float(x), float(y), heading)


def support_box(spec: ObjectSpec) -> Box:
    """The proxy box whose top is the object's support surface (the largest such box)."""
    tops = support_top_boxes(spec, 5e-3)
    if not tops:
        raise InferactError(f"object {spec.name!r} has no box whose top is at its support height {spec.support_height:.3f} m")
    return max(tops, key=lambda b: b.half_size[0] * b.half_size[1])


def _rotate(v: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def place_for_support(spec: ObjectSpec, support: ImpliedSupport, back_margin: float = 0.14) -> Placement:
    """Placement of ``spec`` so its support surface carries the motion.

    Sit: the object's front faces the person's heading (object +y = heading), and the
    pelvis sits ``back_margin`` in front of the seat's back edge (clear of a backrest), or
    at the seat centre when the seat is shallow. Lie: the object's long axis (x) runs along
    the body and the support centre is under the body's midpoint.
    """
    seat = support_box(spec)
    centre = np.array(seat.center[:2])
    if support.kind == "sit":
        yaw = support.heading - np.pi / 2
        depth = seat.half_size[1]
        offset = max(0.0, depth - back_margin)  # pelvis this far behind the seat centre
        target_in_obj = centre + np.array([0.0, -offset])
    else:
        long_axis_x = seat.half_size[0] >= seat.half_size[1]
        yaw = support.heading if long_axis_x else support.heading - np.pi / 2
        target_in_obj = centre
    origin = np.array([support.x, support.y]) - _rotate(target_in_obj, yaw)
    yaw = float((yaw + np.pi) % (2 * np.pi) - np.pi)
    return Placement(float(origin[0]), float(origin[1]), yaw)


LEG_CLEARANCE = 0.02
"""Gap (metres) kept between a leg and the side of a bed."""
BODY_INSET = 0.05
"""A slid bed keeps the lying pelvis and head at least this far (metres) inside its long sides."""
_LEGS = [(sk.BODY_NAMES.index(f"{side}_shin"), sk.BODY_NAMES.index(f"{side}_foot")) for side in ("right", "left")]
_FOOT_REACH = 0.14  # the foot box reaches 0.134 m ahead of the ankle (skeleton: offset 0.045 + half length 0.0885)
_FOOT_DEPTH = 0.05  # ... and 0.05 m below it
_SHIN_RADIUS = 0.05


def _leg_points(motion: Motion, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (N, 3) along both legs in ``frames``, and how far each reaches sideways and down (N,)."""
    pts, reach, depth = [], [], []
    for knee_id, ankle_id in _LEGS:
        knee, ankle = motion.body_pos[frames, knee_id], motion.body_pos[frames, ankle_id]
        for point, r, d in ((knee, _SHIN_RADIUS, _SHIN_RADIUS), ((knee + ankle) / 2, _SHIN_RADIUS, _SHIN_RADIUS),
                            (ankle, _FOOT_REACH, _FOOT_DEPTH)):
            pts.append(point)
            reach.append(np.full(len(point), r))
            depth.append(np.full(len(point), d))
    return np.concatenate(pts), np.concatenate(reach), np.concatenate(depth)


def legs_inside(spec: ObjectSpec, placement: Placement, motion: Motion, frames: np.ndarray, clearance: float = 0.0):
    """(mask (N,) of leg points of ``frames`` inside the support box grown by ``clearance`` sideways,
    their y in the box frame (N,), and their sideways reach (N,))."""
    box = support_box(spec)
    pts, reach, depth = _leg_points(motion, np.asarray(frames, bool))
    local = _in_box_frame(pts[:, :2], placement, box)
    inside = ((np.abs(local[:, 0]) < box.half_size[0] + reach) & (pts[:, 2] - depth < spec.support_height)
              & (np.abs(local[:, 1]) < box.half_size[1] + reach + clearance))
    return inside, local[:, 1], reach


def _in_box_frame(points_xy: np.ndarray, placement: Placement, box: Box) -> np.ndarray:
    """World xy (N, 2) in the frame of an object's box (origin at the box centre)."""
    local = (points_xy - [placement.x, placement.y]) @ np.array(
        [[np.cos(placement.yaw), -np.sin(placement.yaw)], [np.sin(placement.yaw), np.cos(placement.yaw)]])
    return local - np.asarray(box.center[:2])


def clear_legs(spec: ObjectSpec, placement: Placement, motion: Motion, lie_frames: np.ndarray) -> Placement:
    """``placement`` of a bed slid along its width so that the legs of every frame outside ``lie_frames``
    (standing beside it, sitting on its edge) stay out of its support box, as far as the pelvis and head
    of ``lie_frames`` stay ``BODY_INSET`` inside it.

    Without this, a reference-state start next to the bed begins with a foot 8-13 cm inside the
    mattress (lie_down, lie_down_2), and the first physics step kicks the character over."""
    lying = np.asarray(lie_frames, bool)
    hit, y, reach = legs_inside(spec, placement, motion, ~lying, LEG_CLEARANCE)
    if not hit.any():
        return placement
    box = support_box(spec)
    need = box.half_size[1] + reach + LEG_CLEARANCE
    below = hit & (y < 0)  # legs on the box's -y side push it towards +y, and the reverse
    if below.sum() >= (hit & ~below).sum():
        shift = float(np.max(need[below] + y[below]))
    else:
        shift = -float(np.max(need[hit & ~below] - y[hit & ~below]))
    body = np.concatenate([motion.body_pos[lying, 0, :2], motion.body_pos[lying, sk.BODY_NAMES.index("head"), :2]])
    body_y = _in_box_frame(body, placement, box)[:, 1]
    limit = box.half_size[1] - BODY_INSET
    shift = float(np.clip(shift, np.max(body_y) - limit, np.min(body_y) + limit)) if len(body_y) else shift
    dx, dy = _rotate(np.array([0.0, shift]), placement.yaw)
    return Placement(placement.x + float(dx), placement.y + float(dy), placement.yaw)


def best_object_for(support: ImpliedSupport, objects: tuple[ObjectSpec, ...], categories: tuple[str, ...]) -> ObjectSpec:
    """The object of one of ``categories`` whose support height is closest to the motion's."""
    pool = [o for o in objects if o.category in categories]
    if not pool:
        raise InferactError(f"no object of category {', '.join(categories)} in the object set")
    return min(pool, key=lambda o: abs(o.support_height - support.support_height))


SEAT_SLIDES = np.round(np.arange(-0.30, 0.1001, 0.01), 3)
"""Slides (metres, along the sitter's heading) of a seat from ``place_for_support``'s placement that
``fit_seat`` tries: from 0.30 m back (a reclined back needs the backrest far behind the pelvis)
to 0.10 m forward."""
SEAT_PELVIS_INSET = 0.05
"""A slid seat keeps the pelvis centre at least this far (metres) inside its front and back edges."""
_FIT_FRAMES = 120  # frames of the fit, evenly spaced over the sitting frames (cost: about a second)


def fit_seat(motion: Motion, frames: np.ndarray, support: ImpliedSupport,
             objects: tuple[ObjectSpec, ...]) -> tuple[ObjectSpec, Placement, float]:
    """The chair and placement whose boxes the body of the sitting ``frames`` touches but does not enter.

    Each chair starts at ``place_for_support`` and slides along the heading by ``SEAT_SLIDES`` while
    the pelvis stays over its seat. The cost is the median over frames of the deepest penetration's
    magnitude (``reference_clearance``: positive inside an object, negative a gap to it), so a seat
    too high, a seat too low and a backrest through the back all cost, plus its 90th percentile
    where that is inside: a start in a pose 1 cm inside a box is kicked, one 1 cm above drops onto
    it (armchair: chair_kitchen at +1.0 cm in a tenth of its frames lost to chair_dining at +0.0).
    The chair the body rests on scores near zero. Returns (chair, placement, cost in metres)."""
    chairs = [o for o in objects if o.category == "chair"]
    if not chairs:
        raise InferactError("no object of category chair in the object set")
    idx = np.flatnonzero(np.asarray(frames, bool))
    idx = idx[np.linspace(0, len(idx) - 1, min(len(idx), _FIT_FRAMES)).round().astype(int)]
    centres, radii = character_spheres(motion.qpos[idx])
    best = None
    for spec in chairs:
        base, seat = place_for_support(spec, support), support_box(spec)
        pelvis_y = _in_box_frame(np.array([[support.x, support.y]]), base, seat)[0, 1]
        for slide in SEAT_SLIDES:
            if abs(pelvis_y - slide) > seat.half_size[1] - SEAT_PELVIS_INSET:  # pelvis off the seat
                continue
            dx, dy = _rotate(np.array([0.0, slide]), base.yaw)
            placement = Placement(base.x + float(dx), base.y + float(dy), base.yaw)
            depth = deepest_penetration(spec, placement, centres, radii)
            cost = float(np.median(np.abs(depth)) + max(0.0, np.percentile(depth, 90)))
            if best is None or cost < best[2]:
                best = (spec, placement, cost)
    if best is None:
        raise InferactError(f"motion {motion.name!r}: no chair's seat reaches under its pelvis; add a deeper chair to the object set")
    return best


def implied_layout(motion: Motion, frames: np.ndarray, kind: str, objects: tuple[ObjectSpec, ...]) -> tuple[Layout, ImpliedSupport]:
    """One-slot layout with the best-fitting chair (sit: ``fit_seat``) or bed (lie), placed where the motion implies."""
    support = implied_support(motion, frames, kind)
    if kind == "sit":
        spec, placement, _ = fit_seat(motion, frames, support, objects)
    else:
        spec = best_object_for(support, objects, ("bed",))
        placement = clear_legs(spec, place_for_support(spec, support), motion, frames)
    return Layout((Slot(spec.name, placement),)), support
