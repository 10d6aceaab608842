"""Non-collision score (Zhang et al. 2020) of a motion against placed objects.

Per frame: the fraction of body points outside every object (1 when none is inside);
the motion's score is the mean over frames. The kinematic baseline counts a trial as a
success when the score is **at least** 0.85: the paper writes "less than 0.85", which is
inverted against the score's definition (1 = no penetration); we implement the reading that
penalises penetration (see paper/protocol.md).
"""

from __future__ import annotations

import numpy as np

from inferact.scene.placement import box_world_poses
from inferact.scene.types import ObjectSpec, Placement

SUCCESS_THRESHOLD = 0.85


def points_inside_objects(points: np.ndarray, placed: list[tuple[ObjectSpec, Placement]]) -> np.ndarray:
    """Bool mask (...,) of points (..., 3) strictly inside some proxy box of some placed object."""
    inside = np.zeros(points.shape[:-1], bool)
    for spec, placement in placed:
        centers, half, rot = box_world_poses(spec, placement)
        for c, h in zip(centers, half):
            local = (points - c) @ rot  # world -> box axes (rot's columns are the box axes)
            inside |= np.all(np.abs(local) < h, axis=-1)
    return inside


def non_collision_per_frame(points: np.ndarray, valid: np.ndarray, placed: list[tuple[ObjectSpec, Placement]]) -> np.ndarray:
    """Score (T,) for body points (T, M, 3) of which ``valid`` (T, M) count (the merged body's surface)."""
    inside = points_inside_objects(points, placed) & valid
    return 1.0 - inside.sum(1) / np.maximum(valid.sum(1), 1)


def non_collision_score(points: np.ndarray, valid: np.ndarray, placed: list[tuple[ObjectSpec, Placement]]) -> float:
    """Mean over frames of :func:`non_collision_per_frame`."""
    return float(non_collision_per_frame(points, valid, placed).mean())


def kinematic_success(score: float, threshold: float = SUCCESS_THRESHOLD) -> bool:
    """No significant penetration: the non-collision score is at least ``threshold``."""
    return bool(score >= threshold)
