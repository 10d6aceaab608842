"""A procedural motion with two interactions: sit on a chair, stand up, walk on, lie down on a bed.

The multi-object case of the paper (L from the pose clusters) needs a clip with more than one
support. This one is the procedural ``sit`` clip (stand, sit, stand) followed by a transition and
the procedural ``lie`` clip, moved so that the lie clip starts ``walk_distance`` metres ahead of
where the sit clip ends, facing the same way. The transition keeps the standing pose and moves the
root there at walking pace (a glide: the feet slide; neither clip has a gait cycle to borrow). Both
ground-truth objects come along, and the placement is checked: the bed's box keeps clear of the
chair's and of the sit clip's pelvis path, or the walk is lengthened.
"""

from __future__ import annotations

import numpy as np

from inferact.motion.derive import motion_from_qpos
from inferact.motion.ik import quat_mul
from inferact.motion.motion import GroundTruthObject, Motion

BED_HEIGHT = 0.5
"""Support height of the bed (metres); the spec's height is the chair's."""
WALK_SPEED = 0.8
"""Root speed of the transition (m/s)."""
CLEARANCE = 0.3
"""Least gap (metres) between the two objects' footprints."""


def _heading(qpos: np.ndarray) -> float:
    w, x, y, z = qpos[3:7]
    return float(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))


def _move(qpos: np.ndarray, objects: list[GroundTruthObject], yaw: float, pivot: np.ndarray, target: np.ndarray):
    """Rotate by ``yaw`` about ``pivot`` (xy), then move ``pivot`` to ``target``."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    out = qpos.copy()
    out[:, :2] = (qpos[:, :2] - pivot) @ rot.T + target
    out[:, 3:7] = quat_mul(np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]), qpos[:, 3:7])
    moved = []
    for o in objects:
        x, y = rot @ (np.array([o.x, o.y]) - pivot) + target
        moved.append(GroundTruthObject(o.category, o.support_height, float(x), float(y),
                                       float(np.angle(np.exp(1j * (o.yaw + yaw)))), o.size))
    return out, moved


def footprint(o: GroundTruthObject, n: int = 9) -> np.ndarray:
    """(n*n, 2) points filling the object's support box footprint."""
    u = np.linspace(-0.5, 0.5, n)
    U, V = np.meshgrid(u * o.size[0], u * o.size[1], indexing="ij")
    c, s = np.cos(o.yaw), np.sin(o.yaw)
    local = np.stack([U.ravel(), V.ravel()], -1)
    return local @ np.array([[c, -s], [s, c]]).T + np.array([o.x, o.y])


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=-1)))


def sit_then_lie(seat_height: float, seed: int = 0, fps: float = 30.0, walk_distance: float = 1.2) -> Motion:
    """The sit clip, a walk of ``walk_distance`` m (more if the bed would come too close), the lie clip."""
    from inferact.motion.procedural import synthesize

    sit = synthesize("sit", seat_height, seed=seed, fps=fps)
    lie = synthesize("lie", BED_HEIGHT, seed=seed, fps=fps)
    end = sit.qpos[-1]
    heading = _heading(end)
    forward = np.array([np.cos(heading), np.sin(heading)])
    yaw = heading - _heading(lie.qpos[0])
    for distance in walk_distance + 0.3 * np.arange(10):
        target = end[:2] + distance * forward
        lie_q, lie_objects = _move(lie.qpos, lie.layout, yaw, lie.qpos[0, :2], target)
        bed = footprint(lie_objects[0])
        if _gap(bed, footprint(sit.layout[0])) >= CLEARANCE and _gap(bed, sit.qpos[:, :2]) >= CLEARANCE:
            break
    else:  # pragma: no cover - the sit clip ends facing away from its chair, so a longer walk always clears it
        raise RuntimeError("could not place the bed clear of the chair")
    n = max(2, int(round(distance / WALK_SPEED * fps)))
    s = np.linspace(0.0, 1.0, n + 2)[1:-1, None]
    s = s * s * (3 - 2 * s)  # ease in and out
    walk = (1 - s) * end[None] + s * lie_q[0][None]
    walk[:, 3:7] /= np.linalg.norm(walk[:, 3:7], axis=1, keepdims=True)
    qpos = np.concatenate([sit.qpos, walk, lie_q])
    none = np.zeros(n, bool)
    contact = np.concatenate([sit.contact_gt, none, lie.contact_gt])
    layout = [sit.layout[0], lie_objects[0]]
    return motion_from_qpos(f"sit_lie_h{seat_height:.2f}_s{int(seed)}", fps, qpos, contact=contact,
                            source="procedural:sit_lie", layout=layout, contact_gt=contact)
