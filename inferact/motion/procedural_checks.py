"""The body geometry of a kinematic motion that physical-plausibility measures are built on.

Geom sample spheres, the signed distance to a support box, the foot soles and the centre of
mass: used by the procedural generator (to size seats so that thighs do not sink in) and by
contact estimation. The tests' measures built on them (foot sliding, penetration, support
contact, balance) are in ``tests/motion_checks.py``. Functions take qpos (T, 35) in world
coordinates (or world points) and return numpy arrays.

Geoms are reduced to sample spheres: a sphere is itself, a capsule is 9
spheres along its segment (the capsule is their union up to <1 mm at this
spacing), a box is the 27 points of a 3x3x3 grid over its surface with radius 0.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.mjcf import humanoid_model
from inferact.motion.motion import GroundTruthObject

FOOT_BODY_IDS = (sk.BODY_NAMES.index("right_foot"), sk.BODY_NAMES.index("left_foot"))
_FOOT_GEOM = sk.BODIES[FOOT_BODY_IDS[0]].geoms[0]


@functools.lru_cache(maxsize=1)
def _geom_table():
    """(geom ids, body index per geom, local sample offsets per geom, radius per sample, geom of each sample)."""
    model = humanoid_model()
    gids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in sk.GEOM_NAMES]
    offsets, radii, owner = [], [], []
    for k, g in enumerate(gids):
        size = model.geom_size[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
            pts, r = np.zeros((1, 3)), np.full(1, size[0])
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            u = np.linspace(-1.0, 1.0, 9)
            pts, r = np.stack([0 * u, 0 * u, u * size[1]], 1), np.full(9, size[0])
        else:  # box
            grid = np.stack(np.meshgrid(*[np.array([-1.0, 0.0, 1.0])] * 3, indexing="ij"), -1).reshape(-1, 3)
            pts, r = grid * size[:3], np.zeros(27)
        offsets.append(pts)
        radii.append(r)
        owner.append(np.full(len(pts), k))
    return gids, np.concatenate(radii), np.concatenate(owner), offsets


def geom_samples(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample-sphere centres (T, N, 3), radii (N,) and the geom index (into GEOM_NAMES) of each sample."""
    model = humanoid_model()
    data = mujoco.MjData(model)
    gids, radii, owner, offsets = _geom_table()
    qpos = np.asarray(qpos, dtype=np.float64)
    out = np.empty((len(qpos), len(radii), 3))
    for t, q in enumerate(qpos):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        parts = []
        for g, off in zip(gids, offsets):
            parts.append(data.geom_xpos[g] + off @ data.geom_xmat[g].reshape(3, 3).T)
        out[t] = np.concatenate(parts)
    return out, radii, owner


def box_signed_distance(points: np.ndarray, obj: GroundTruthObject) -> np.ndarray:
    """Signed distance (negative inside) from world points (..., 3) to the object's support box."""
    w, d, h = obj.size
    c, s = np.cos(obj.yaw), np.sin(obj.yaw)
    rel = points - np.array([obj.x, obj.y, h / 2])
    local = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]], -1)
    q = np.abs(local) - np.array([w / 2, d / 2, h / 2])
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return outside + inside


def foot_soles(qpos: np.ndarray) -> np.ndarray:
    """The 4 bottom corners (T, 2, 4, 3) of the right and left foot boxes."""
    model = humanoid_model()
    data = mujoco.MjData(model)
    hx, hy, hz = _FOOT_GEOM.size
    cx, cy, cz = _FOOT_GEOM.pos
    corners = np.array([[cx + a * hx, cy + b * hy, cz - hz] for a in (-1, 1) for b in (-1, 1)])
    out = np.empty((len(qpos), 2, 4, 3))
    for t, q in enumerate(np.asarray(qpos, dtype=np.float64)):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        for k, b in enumerate(FOOT_BODY_IDS):
            out[t, k] = data.xpos[b + 1] + corners @ data.xmat[b + 1].reshape(3, 3).T
    return out


def centre_of_mass(qpos: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass (T, 3)."""
    model = humanoid_model()
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), 3))
    for t, q in enumerate(np.asarray(qpos, dtype=np.float64)):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        out[t] = data.subtree_com[1]
    return out
