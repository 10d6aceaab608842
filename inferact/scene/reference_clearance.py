"""How deep a reference motion's body reaches into an object: the fit test for an implied object.

A reference-state start puts the simulated character exactly in a reference pose. Where that pose
overlaps the object (a reclined torso through a vertical backrest, thighs below a seat top), MuJoCo
pushes the bodies apart in the first substeps and the episode ends within a few steps; a placement
is only trackable when the reference's body touches the support without going into it.

The character is covered by spheres from its own collision geoms (kinematics through MuJoCo):
spheres as they are, each capsule by five spheres along its axis, each foot box by three spheres of
its half height along its length. Objects are their proxy boxes (``ObjectSpec.boxes``).
"""

from __future__ import annotations

import numpy as np

from inferact.character import skeleton as sk
from inferact.character.kinematics import geom_poses
from inferact.scene.types import ObjectSpec, Placement

_CAPSULE_SPHERES = 5
_BOX_SPHERES = 3


def _geom_spheres(g) -> tuple[np.ndarray, float, int]:
    """(offsets along the axis, radius, axis) of the spheres covering humanoid geom ``g`` in its frame."""
    if g.kind == "sphere":
        return np.zeros(1), g.size[0], 2
    if g.kind == "capsule":  # MuJoCo's capsule frame: z along the segment, centred on its midpoint
        half = np.linalg.norm(np.subtract(g.fromto[3:], g.fromto[:3])) / 2
        return np.linspace(-half, half, _CAPSULE_SPHERES), g.size[0], 2
    axis = int(np.argmax(g.size))  # box (the feet): spheres of the smallest half size along the longest axis
    radius = min(g.size)
    return np.linspace(-(g.size[axis] - radius), g.size[axis] - radius, _BOX_SPHERES), radius, axis


def _geoms():
    return [g for body in sk.BODIES for g in body.geoms]


def character_spheres(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (T, S, 3) and radii (S,) of the spheres covering the humanoid in poses ``qpos`` (T, 35)."""
    pos, mat = geom_poses(qpos)
    centres, radii = [], []
    for i, g in enumerate(_geoms()):
        offsets, radius, axis = _geom_spheres(g)
        for offset in offsets:
            centres.append(pos[:, i] + offset * mat[:, i, :, axis])
            radii.append(radius)
    return np.stack(centres, 1), np.asarray(radii)


def sphere_geoms() -> np.ndarray:
    """(S,) index (into the humanoid's geoms, body order) of the geom each of ``character_spheres``' spheres covers."""
    return np.concatenate([np.full(len(_geom_spheres(g)[0]), i) for i, g in enumerate(_geoms())])


def deepest_penetration(spec: ObjectSpec, placement: Placement, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Per frame (T,), how far the deepest sphere reaches into any box of ``spec`` placed at ``placement``
    (metres; negative: the gap between the character and the object's nearest box)."""
    c, s = np.cos(placement.yaw), np.sin(placement.yaw)
    dx, dy = centres[..., 0] - placement.x, centres[..., 1] - placement.y
    local = np.stack([c * dx + s * dy, -s * dx + c * dy, centres[..., 2]], -1).astype(np.float32)
    box_centre = np.asarray([b.center for b in spec.boxes], np.float32)[:, None, None]
    box_half = np.asarray([b.half_size for b in spec.boxes], np.float32)[:, None, None]
    q = np.abs(local[None] - box_centre) - box_half  # (B, T, S, 3)
    signed = np.sqrt(np.square(np.maximum(q, 0.0)).sum(-1)) + np.minimum(q.max(-1), 0.0)  # box SDF
    return (radii - signed).max(axis=(0, 2)).astype(np.float64)
