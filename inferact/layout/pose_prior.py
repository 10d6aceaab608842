"""Pose priors (Eq. 5): clusters of the pelvis poses of contact frames, and the distance of a placement to them.

The pelvis pose of a frame is (x, y, heading). Heading is the direction the pelvis faces (its local
+x projected on the floor); when the pelvis lies (local +x within 30 deg of vertical) the heading is
ill-defined and such frames only constrain position: a cluster of mostly lying frames has yaw weight 0.

Frames labelled contact are clustered by agglomerative clustering (average linkage, a distance
threshold in metres) on (x, y, s cos h, s sin h) with s = ``yaw_scale`` metres per radian; small
clusters are dropped; the rest, largest first, are the priors q_bar and their number sets L.

A placement q is not compared with q_bar directly (the object origin is not where the pelvis
goes): its *support point* (origin + R(yaw) p, p the object's prior point: ``ObjectSpec.support_center``, or
with ``prior.seat_depth`` a fronted seat's rest point, ``inferact.scene.seats``) is compared with the
pelvis xy, and its front direction (object +y rotated by yaw, where a sitter faces) with the pelvis
heading: d^2 = |s - p|^2 + w (yaw_scale * wrap(yaw + pi/2 - h))^2. With ``prior.height_scale`` > 0 the
object's support height is compared with the height the cluster's frames need (the median of
:func:`support_heights`), adding (height_scale * (support_height - h_needed))^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from inferact.layout.config import PriorConfig
from inferact.layout.frame_value import _quat_to_matrix

UPRIGHT_MIN_HORIZONTAL = 0.5
"""|horizontal part| of the pelvis +x axis above which the heading counts (cos 60 deg from vertical)."""
SEAT_FOOTPRINT = 0.12
"""Horizontal radius (metres) around the pelvis inside which the lowest point of the pelvis and thighs is what a
support carries: the thighs (radius 0.055 m) hang 3.5 cm below the pelvis sphere, so on a seat they carry the
pelvis. On the procedural sits it is the seat within 0.5 cm from 0.3 to 0.45 m (0.534 at 0.55 m, where the thighs
slope down over a perch's front edge). On the real clips it is 0.462 m (armchair) and 0.478 m (chair_mo); their
simulated pelvis rested 1.4 cm below the reference on a 0.42 m armchair (armchair), 1.2 cm below on a 0.48 m
kitchen chair and 7 cm below on the 0.42 m rock (chair_mo). The pelvis sphere alone (the implied support's rule)
gives 0.487 and 0.527 m."""
SEATED_GEOMS = ("pelvis", "right_thigh", "left_thigh")
"""The humanoid geoms a seat or bed carries (a perched sitter's feet, tucked under the pelvis, do not count)."""


@dataclass(frozen=True)
class PosePriors:
    """Priors of one motion, largest cluster first."""

    centres: np.ndarray
    """(K, 3) x, y, heading (radians)."""
    yaw_weight: np.ndarray
    """(K,) 1 where the heading is meaningful (upright sitting), 0 for lying clusters."""
    sizes: np.ndarray
    """(K,) frames in each cluster."""
    heights: np.ndarray | None = None
    """(K,) the support height each cluster's frames need (median of :func:`support_heights`); None when the
    clustering was given no heights."""

    @property
    def count(self) -> int:
        return int(len(self.centres))

    def to_dict(self) -> dict:
        out = {"centres": self.centres.tolist(), "yaw_weight": self.yaw_weight.tolist(), "sizes": self.sizes.tolist()}
        if self.heights is not None:
            out["heights"] = self.heights.tolist()
        return out


def empty_priors() -> PosePriors:
    return PosePriors(np.zeros((0, 3), np.float32), np.zeros((0,), np.float32), np.zeros((0,), np.int64))


def pelvis_poses(qpos: np.ndarray, body_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((T, 3) pelvis x, y, heading; (T,) bool upright) of a clip."""
    forward = _quat_to_matrix(np.asarray(qpos)[:, 3:7])[:, :, 0]
    horizontal = np.linalg.norm(forward[:, :2], axis=1)
    heading = np.arctan2(forward[:, 1], forward[:, 0])
    xy = np.asarray(body_pos)[:, 0, :2]
    return np.concatenate([xy, heading[:, None]], axis=1), horizontal > UPRIGHT_MIN_HORIZONTAL


def support_heights(qpos: np.ndarray, body_pos: np.ndarray) -> np.ndarray:
    """(T,) per frame, the lowest point of the :data:`SEATED_GEOMS` (their collision spheres,
    ``scene.reference_clearance.character_spheres``) within :data:`SEAT_FOOTPRINT` of the pelvis, horizontally:
    the height a support must have to carry that frame's pose (metres), for the frames a support carries (a
    standing frame's value is its knees'). From the motion alone."""
    from inferact.character import skeleton as sk
    from inferact.scene.reference_clearance import character_spheres, sphere_geoms

    centres, radii = character_spheres(np.asarray(qpos))
    seated = np.isin(sphere_geoms(), [sk.GEOM_NAMES.index(g) for g in SEATED_GEOMS])
    pelvis = np.asarray(body_pos)[:, 0, :2]
    near = (np.linalg.norm(centres[..., :2] - pelvis[:, None], axis=-1) < SEAT_FOOTPRINT) & seated[None]
    return np.where(near, centres[..., 2] - radii, np.inf).min(axis=1).astype(np.float32)


def _features(poses: np.ndarray, upright: np.ndarray, yaw_scale: float) -> np.ndarray:
    s = yaw_scale * upright.astype(np.float64)
    return np.stack([poses[:, 0], poses[:, 1], s * np.cos(poses[:, 2]), s * np.sin(poses[:, 2])], axis=1)


def cluster_contact_poses(poses: np.ndarray, upright: np.ndarray, labels: np.ndarray, config: PriorConfig,
                          heights: np.ndarray | None = None) -> PosePriors:
    """Cluster the pelvis poses of the frames where ``labels`` is true (see the module docstring); ``heights``
    (T,): per frame support heights (:func:`support_heights`), whose median per cluster the priors carry."""
    from sklearn.cluster import AgglomerativeClustering

    idx = np.flatnonzero(np.asarray(labels, bool))
    if len(idx) < config.min_contact_frames:
        return empty_priors()
    if len(idx) > config.max_cluster_frames:
        idx = idx[np.linspace(0, len(idx) - 1, config.max_cluster_frames).round().astype(int)]
    p, up = np.asarray(poses, np.float64)[idx], np.asarray(upright, bool)[idx]
    h = None if heights is None else np.asarray(heights, np.float64)[idx]
    feats = _features(p, up, config.yaw_scale)
    if len(idx) == 1:
        assign = np.zeros(1, int)
    else:
        assign = AgglomerativeClustering(n_clusters=None, distance_threshold=config.distance_threshold,
                                         linkage="average").fit_predict(feats)
    centres, weights, sizes, needed = [], [], [], []
    for k in np.unique(assign):
        members = assign == k
        if members.sum() < max(1, config.min_cluster_fraction * len(idx)):
            continue
        upr = up[members]
        heading = p[members, 2][upr] if upr.any() else p[members, 2]
        yaw = float(np.arctan2(np.sin(heading).mean(), np.cos(heading).mean()))
        centres.append([*p[members, :2].mean(0), yaw])
        weights.append(1.0 if upr.mean() > 0.5 else 0.0)
        sizes.append(int(members.sum()))
        needed.append(float(np.median(h[members])) if h is not None else 0.0)
    if not centres:
        return empty_priors()
    order = np.argsort(-np.asarray(sizes), kind="stable")
    return PosePriors(np.asarray(centres, np.float32)[order], np.asarray(weights, np.float32)[order],
                      np.asarray(sizes)[order], None if h is None else np.asarray(needed, np.float32)[order])


def prior_arrays(priors: list[PosePriors], num_slots: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per motion, the first ``num_slots`` priors as arrays: centres (M, L, 3), yaw weights (M, L), counts (M,)
    and support heights (M, L; 0 where none, or where the priors carry no heights)."""
    M = len(priors)
    centres = np.zeros((M, num_slots, 3), np.float32)
    weights = np.zeros((M, num_slots), np.float32)
    counts = np.zeros((M,), np.int32)
    heights = np.zeros((M, num_slots), np.float32)
    for m, pr in enumerate(priors):
        k = min(pr.count, num_slots)
        centres[m, :k], weights[m, :k], counts[m] = pr.centres[:k], pr.yaw_weight[:k], k
        if pr.heights is not None:
            heights[m, :k] = pr.heights[:k]
    return centres, weights, counts, heights


def support_points(ids, placements, prior_points):
    """(B, L, 2) world xy of each placed object's prior point (origin + R(yaw) prior_points[id])."""
    sc = jnp.asarray(prior_points)[jnp.maximum(ids, 0)]
    c, s = jnp.cos(placements[..., 2]), jnp.sin(placements[..., 2])
    x = placements[..., 0] + c * sc[..., 0] - s * sc[..., 1]
    y = placements[..., 1] + s * sc[..., 0] + c * sc[..., 1]
    return jnp.stack([x, y], axis=-1)


def prior_sq_distance(ids, placements, centres, yaw_weight, prior_points, yaw_scale: float, lying_points=None,
                      object_heights=None, needed_heights=None, height_scale: float = 0.0):
    """(B, L) ||q - q_bar||^2 as defined in the module docstring (centres (B, L, 3), yaw_weight (B, L)).
    ``lying_points`` (N, 2): the prior points a lying cluster (yaw weight 0) is compared with instead.
    ``height_scale`` > 0: ``object_heights`` (N,) support heights against ``needed_heights`` (B, L) too."""
    s = support_points(ids, placements, prior_points)
    if lying_points is not None:
        s = jnp.where((yaw_weight > 0.5)[..., None], s, support_points(ids, placements, lying_points))
    d_xy = jnp.sum(jnp.square(s - centres[..., :2]), axis=-1)
    front = placements[..., 2] + jnp.pi / 2
    d_yaw = (front - centres[..., 2] + jnp.pi) % (2 * jnp.pi) - jnp.pi
    d2 = d_xy + yaw_weight * jnp.square(yaw_scale * d_yaw)
    if height_scale > 0:
        d_h = jnp.asarray(object_heights)[jnp.maximum(ids, 0)] - needed_heights
        d2 = d2 + jnp.square(height_scale * d_h)
    return d2


def paper_eq5_sq_distance(placements, centres):
    """(B, L) Eq. (5) read literally: ||q - q_bar||^2 with q the placement (origin x, y, yaw) and q_bar the
    cluster centre (pelvis x, y, heading); the yaw difference is wrapped to [-pi, pi) and counts in radians."""
    d_xy = jnp.sum(jnp.square(placements[..., :2] - centres[..., :2]), axis=-1)
    d_yaw = (placements[..., 2] - centres[..., 2] + jnp.pi) % (2 * jnp.pi) - jnp.pi
    return d_xy + jnp.square(d_yaw)
