"""Physical-plausibility measures of a kinematic motion against its ground-truth support.

Used by the procedural generator (to size seats so that thighs do not sink in)
and by the tests (foot sliding, penetration, support contact, balance). All
functions take qpos (T, 35) in world coordinates and return numpy arrays.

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


def support_penetration(qpos: np.ndarray, obj: GroundTruthObject, geoms: tuple[str, ...] | None = None) -> np.ndarray:
    """Deepest penetration (T,) of any body geom (or only ``geoms``) into the support box; <= 0 means clear."""
    pts, radii, owner = geom_samples(qpos)
    pen = radii[None] - box_signed_distance(pts, obj)
    if geoms is not None:
        pen = pen[:, np.isin(owner, [sk.GEOM_NAMES.index(g) for g in geoms])]
    return pen.max(axis=1)


def floor_penetration(qpos: np.ndarray) -> np.ndarray:
    """Deepest penetration (T,) of any body geom below the floor z = 0."""
    pts, radii, _ = geom_samples(qpos)
    return (radii[None] - pts[..., 2]).max(axis=1)


def geom_lowest_z(qpos: np.ndarray, geom: str) -> np.ndarray:
    """Lowest point (T,) of one named geom."""
    pts, radii, owner = geom_samples(qpos)
    sel = owner == sk.GEOM_NAMES.index(geom)
    return (pts[:, sel, 2] - radii[sel][None]).min(axis=1)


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


def foot_stance(soles: np.ndarray, fps: float, support_heights=(0.0,), height_tol=0.02, speed_tol=0.1) -> np.ndarray:
    """Stance mask (T, 2): the foot's sole is flat at the floor or a support top and nearly static."""
    low, high = soles[..., 2].min(-1), soles[..., 2].max(-1)
    on_surface = np.zeros(low.shape, bool)
    for h in support_heights:
        on_surface |= (np.abs(low - h) < height_tol) & (high - h < height_tol)
    centre = soles.mean(axis=2)
    speed = np.zeros(low.shape)
    speed[1:-1] = np.linalg.norm(centre[2:, :, :2] - centre[:-2, :, :2], axis=-1) * fps / 2
    speed[0], speed[-1] = speed[1], speed[-2]
    return on_surface & (speed < speed_tol)


def foot_sliding(soles: np.ndarray, stance: np.ndarray) -> float:
    """Largest horizontal drift (m) of a foot's sole centre over any contiguous stance interval."""
    worst = 0.0
    centre = soles.mean(axis=2)[..., :2]
    for k in range(2):
        t = 0
        T = len(stance)
        while t < T:
            if not stance[t, k]:
                t += 1
                continue
            start = t
            while t < T and stance[t, k]:
                t += 1
            seg = centre[start:t, k]
            worst = max(worst, float(np.linalg.norm(seg - seg[0], axis=-1).max()))
    return worst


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


def com_support_margin(qpos: np.ndarray, soles: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """Signed distance (T,) of the CoM's floor projection inside the convex hull of the given feet's soles.

    ``feet`` (T, 2) bool selects which feet support each frame; positive = inside. Frames with no
    supporting foot get -inf.
    """
    from scipy.spatial import ConvexHull

    com = centre_of_mass(qpos)[:, :2]
    out = np.full(len(qpos), -np.inf)
    for t in range(len(qpos)):
        pts = soles[t, feet[t]].reshape(-1, 3)[:, :2]
        if len(pts) < 3:
            continue
        hull = ConvexHull(pts)
        # hull.equations: n . x + c <= 0 inside, n unit
        out[t] = float(np.min(-(hull.equations[:, :2] @ com[t] + hull.equations[:, 2])))
    return out


def rolling_stance(soles: np.ndarray, fps: float, support_heights=(0.0,), height_tol=0.02, speed_tol=0.1) -> np.ndarray:
    """Stance mask (T, 2) that includes toe roll: the lowest sole corner within ``height_tol`` of the
    floor or a support top and the sole's front edge (the roll's pivot) nearly static."""
    lowest = soles[..., 2].min(-1)
    on_surface = np.zeros(lowest.shape, bool)
    for h in support_heights:
        on_surface |= np.abs(lowest - h) < height_tol
    front = front_edge(soles)
    speed = np.zeros(lowest.shape)
    speed[1:-1] = np.linalg.norm(front[2:, :, :2] - front[:-2, :, :2], axis=-1) * fps / 2
    speed[0], speed[-1] = speed[1], speed[-2]
    return on_surface & (speed < speed_tol)


def front_edge(soles: np.ndarray) -> np.ndarray:
    """Midpoint (T, 2, 3) of each sole's front edge (corners 2 and 3 of :func:`foot_soles`)."""
    return soles[:, :, 2:].mean(axis=2)


def rolling_support_margin(qpos: np.ndarray, soles: np.ndarray, stance: np.ndarray, support_heights=(0.0,), height_tol=0.02) -> np.ndarray:
    """Signed distance (T,) of the CoM's floor projection to the support polygon; positive = inside.

    The polygon is the convex hull of the sole corners of the stance feet that touch a surface
    (within ``height_tol`` of the floor or a support top), so a toe-rolled foot supports only along
    its front edge; a degenerate polygon (an edge) gives minus the distance to it.
    """
    from scipy.spatial import ConvexHull, QhullError

    com = centre_of_mass(qpos)[:, :2]
    heights = np.asarray(support_heights, float)
    out = np.full(len(qpos), -np.inf)
    for t in range(len(qpos)):
        pts = []
        for k in range(2):
            if not stance[t, k]:
                continue
            z = soles[t, k, :, 2]
            surface = heights[np.argmin(np.abs(heights - z.min()))]
            pts.append(soles[t, k, np.abs(z - surface) < height_tol, :2])
        pts = np.concatenate(pts) if pts else np.zeros((0, 2))
        if len(pts) == 0:
            continue
        try:
            eq = ConvexHull(pts).equations
            inside = float(np.min(-(eq[:, :2] @ com[t] + eq[:, 2])))
            if inside > 0:
                out[t] = inside
                continue
        except (QhullError, ValueError):
            pass
        a, b = pts[:, None], pts[None]
        ab = b - a
        u = np.clip(np.einsum("ijk,ijk->ij", com[t] - a, ab) / np.maximum(np.einsum("ijk,ijk->ij", ab, ab), 1e-12), 0, 1)
        out[t] = -float(np.linalg.norm(com[t] - (a + u[..., None] * ab), axis=-1).min())
    return out
