"""Contact points from the kinematic contact estimate, pooled, downsampled and split into instances.

SUMMON takes per-vertex contact labels from ContactFormer; here the stand-in is the
kinematic estimate (which frames, which bodies rest on something that is not the floor).
A contact body contributes, in its contact frames, its downward-facing surface points near the
frame's support height: the pelvis' lowest point when the pelvis is a contact body (a seat or
bed carries the buttocks), else the lowest point of any contact body. The band keeps parts that
hang off the support (a thigh sloping down past a seat's front edge, hands beside the seat) out
of the contact set. In seated frames (the torso is not a contact body) only the hip end of each
thigh counts: a horizontal thigh reaches past a seat's front edge with nothing under its
knee end, and the kinematic estimate cannot see where the seat ends. Points are pooled over frames, voxel-downsampled and clustered with
DBSCAN: one cluster, one object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import DBSCAN

from baselines.summon.body_geometry import BodyPoints
from inferact.character import skeleton as sk
from inferact.errors import InferactError


@dataclass(frozen=True)
class ContactConfig:
    """How contact points are gathered and grouped."""

    normal_z_max: float = -0.3
    """A contact body's surface point counts when its outward normal's z is at most this (it faces down)."""
    band_above: float = 0.03
    """Points may lie at most this far (metres) above the frame's support height."""
    band_below: float = 0.05
    """Points may lie at most this far (metres) below the frame's support height (a thigh can sit
    a little lower than the pelvis sphere's bottom)."""
    voxel: float = 0.05
    """Voxel edge (metres) for downsampling the pooled contact points (one mean point per voxel)."""
    dbscan_eps: float = 0.3
    """DBSCAN neighbourhood radius (metres); clusters further apart than this are separate objects.
    A lying humanoid's hip ends of the thighs hover above the band (its pelvis sphere carries the
    hips), leaving a 0.2-0.25 m hole in a bed's contact cloud between buttocks and knees; 0.25 split
    one bed into two or three instances on some procedural lies, 0.3 keeps it whole."""
    dbscan_min_samples: int = 3
    """DBSCAN core-point threshold (downsampled points)."""
    min_cluster_points: int = 5
    """Clusters with fewer downsampled points are dropped as spurious contacts."""
    seated_thigh_fraction: float = 0.25
    """In frames whose torso is not a contact body, thigh points count only up to this fraction
    of the hip-to-knee length (1: the whole thigh)."""
    max_points: int = 512
    """At most this many points per cluster go into the placement loss (an even subsample beyond)."""


def check_contact_estimate(frames: np.ndarray, parts: np.ndarray, num_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate a contact estimate's arrays against the motion; returns (frames (T,), parts (T, 15)) as bool."""
    frames, parts = np.asarray(frames, bool), np.asarray(parts, bool)
    if frames.shape != (num_frames,) or parts.shape != (num_frames, sk.NUM_BODIES):
        raise InferactError(
            f"contact estimate has frames {frames.shape} and parts {parts.shape}, expected ({num_frames},) and "
            f"({num_frames}, {sk.NUM_BODIES}); recompute it for this motion"
        )
    return frames, parts & frames[:, None]


THIGHS = tuple((sk.BODY_NAMES.index(f"{s}_thigh"), sk.BODY_NAMES.index(f"{s}_shin")) for s in ("right", "left"))


def seated_thigh_mask(body: BodyPoints, parts: np.ndarray, body_pos: np.ndarray, fraction: float) -> np.ndarray:
    """(T, M) False for thigh points beyond ``fraction`` of the hip-to-knee length in frames whose torso is not in contact."""
    keep = np.ones(body.points.shape[:2], bool)
    seated = ~parts[:, sk.BODY_NAMES.index("torso")]
    for thigh, shin in THIGHS:
        cols = np.flatnonzero(body.body == thigh)
        hip, knee = body_pos[:, thigh, None], body_pos[:, shin, None]  # the shin's frame sits at the knee
        axis = knee - hip
        along = np.sum((body.points[:, cols] - hip) * axis, -1) / np.maximum(np.sum(axis * axis, -1), 1e-9)
        keep[:, cols] = ~seated[:, None] | (along <= fraction)
    return keep


def contact_points(
    body: BodyPoints, frames: np.ndarray, parts: np.ndarray, config: ContactConfig = ContactConfig(), body_pos: np.ndarray | None = None,
    return_frames: bool = False,
):
    """Pooled contact points (P, 3): the lowest, downward-facing surface patch of each contact body in its contact frames.

    ``body_pos`` (T, 15, 3): the motion's body frame positions, needed to trim seated thighs
    (no trimming when None). ``return_frames``: also the (P,) frame index of each point.
    """
    frames, parts = check_contact_estimate(frames, parts, body.points.shape[0])
    z = np.where(body.on_surface, body.points[..., 2], np.inf)
    lowest = np.stack([z[:, body.body == b].min(1) for b in range(sk.NUM_BODIES)], 1)  # (T, 15)
    pelvis = sk.BODY_NAMES.index("pelvis")
    support = np.where(parts[:, pelvis], lowest[:, pelvis], np.where(parts, lowest, np.inf).min(1))  # (T,)
    select = (
        parts[:, body.body]
        & body.on_surface
        & (body.normals[..., 2] <= config.normal_z_max)
        & (body.points[..., 2] <= support[:, None] + config.band_above)
        & (body.points[..., 2] >= support[:, None] - config.band_below)
    )
    if body_pos is not None and config.seated_thigh_fraction < 1.0:
        select &= seated_thigh_mask(body, parts, body_pos, config.seated_thigh_fraction)
    if return_frames:
        return body.points[select], np.nonzero(select)[0]
    return body.points[select]


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel: the mean of the points in it (order: by voxel key)."""
    if len(points) == 0:
        return points.reshape(0, 3)
    keys = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse.ravel(), points)
    return sums / counts[:, None]


def cluster_contacts(points: np.ndarray, config: ContactConfig = ContactConfig()) -> list[np.ndarray]:
    """Split downsampled contact points into instances (DBSCAN), largest first; noise and tiny clusters dropped."""
    if len(points) < max(config.dbscan_min_samples, config.min_cluster_points):
        return []
    labels = DBSCAN(eps=config.dbscan_eps, min_samples=config.dbscan_min_samples).fit_predict(points)
    clusters = [points[labels == k] for k in np.unique(labels) if k >= 0]
    clusters = [c for c in clusters if len(c) >= config.min_cluster_points]
    clusters.sort(key=len, reverse=True)
    out = []
    for c in clusters:
        if len(c) > config.max_points:  # even subsample, deterministic
            c = c[np.linspace(0, len(c) - 1, config.max_points).astype(int)]
        out.append(c)
    return out
