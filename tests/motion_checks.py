"""Test-only measures of a kinematic motion: physical plausibility against its ground-truth support, and two rotation helpers.

The plausibility checks (penetration, foot sliding, stance, balance) are built on the body geometry of
:mod:`inferact.motion.procedural_checks` and take qpos (T, 35) in world coordinates; the rotation helpers
(quaternions xyzw, matrices acting on column vectors) are the references the tests check
:mod:`inferact.motion.rotations` against (``matrix_to_euler_xyz``, ``hinge_angle_projection``).
"""

from __future__ import annotations

import numpy as np

from inferact.character import skeleton as sk
from inferact.motion.motion import GroundTruthObject
from inferact.motion.procedural_checks import box_signed_distance, centre_of_mass, geom_samples
from inferact.motion.rotations import rot_x, rot_y, rot_z, wrap_angle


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
    """Midpoint (T, 2, 3) of each sole's front edge (corners 2 and 3 of :func:`inferact.motion.procedural_checks.foot_soles`)."""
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


# ---------------------------------------------------------------- rotations


def euler_xyz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """R = Rx(a) Ry(b) Rz(c) for angles (..., 3) = (a, b, c): three hinges applied x, then y, then z (intrinsic XYZ)."""
    return rot_x(angles[..., 0]) @ rot_y(angles[..., 1]) @ rot_z(angles[..., 2])


def hinge_angle_twist(q: np.ndarray, axis: int) -> np.ndarray:
    """Twist angle of xyzw quaternions q (..., 4) about x/y/z (swing-twist decomposition), in (-pi, pi]."""
    return wrap_angle(2.0 * np.arctan2(q[..., axis], q[..., 3]))
