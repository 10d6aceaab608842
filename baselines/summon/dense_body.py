"""The non-collision score on a body as dense and as voluminous as SUMMON's SMPL-X mesh.

SUMMON scores penetration on the SMPL-X body's 10,475 vertices, spaced about 1.3 cm over an adult's
skin. Our humanoid's collision capsules are thin (limbs of 4-6 cm radius; the whole body holds far
less volume than an adult), so a seat placed where SMPL-X's buttocks and thighs would sink into it
touches no capsule point, and the score is >= 0.98 on every placed trial. Here every geom is
inflated by one offset ``d`` (capsule and sphere radii + d, boxes rounded by d: the exact offset
surface of each primitive) chosen so that the union of the inflated geoms, in the rest pose, holds
:data:`SMPL_BODY_VOLUME`; its surface is sampled about :data:`SMPL_VERTEX_SPACING` apart (the
samples of :func:`body_geometry.local_samples` moved d along their normals), points buried inside
another inflated geom dropped. The inflation is a single number for the whole body: SMPL's fat is
not uniform, but nothing finer is available without the SMPL model.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from baselines.summon.noncollision import points_inside_objects
from inferact.scene.types import ObjectSpec, Placement

SMPL_BODY_VOLUME = 0.070
"""m^3: an adult of 1.70 m and 70 kg at the human body's density (~1000 kg/m^3), the SAMP subjects' build."""
SMPL_VERTEX_SPACING = 0.015
"""m: SMPL-X's mean vertex spacing (10,475 vertices over ~1.9 m^2 of skin is ~1.35 cm)."""
FRAME_CHUNK = 64
"""Frames scored per block (bounds memory on long whole clips)."""


def _rest_qpos() -> np.ndarray:
    from inferact.character import skeleton as sk

    q = np.zeros((1, sk.QPOS_DIM))
    q[0, 2], q[0, 3] = 1.0, 1.0  # root up in the air, identity orientation, every hinge at 0
    return q


@lru_cache(maxsize=4)
def inflation_for_volume(volume: float = SMPL_BODY_VOLUME, voxel: float = 0.01) -> float:
    """The offset d (metres) whose inflated rest-pose body holds ``volume`` (union of the geoms, on a grid)."""
    from baselines.summon.sdf import body_primitives, merged_body_sdf
    from inferact.character.kinematics import geom_poses

    pos, mat = geom_poses(_rest_qpos())
    prims = body_primitives(pos, mat)
    pad = 0.2
    ends = np.concatenate([prims.seg_a[0], prims.seg_b[0], prims.box_center[0]])
    lo, hi = ends.min(0) - pad, ends.max(0) + pad
    axes = [np.arange(lo[i], hi[i], voxel) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    sdf = np.sort(merged_body_sdf(nodes, prims))
    k = int(round(volume / voxel**3))  # the k nodes with the smallest SDF make up the volume
    if k >= len(sdf):
        raise ValueError(f"body volume {volume} m^3 does not fit the sampling box; raise the padding")
    return float(max(sdf[k], 0.0))


@dataclass(frozen=True)
class DenseBody:
    """Samples of the inflated body surface in the geoms' own frames."""

    points: np.ndarray
    """(M, 3) positions in the owning geom's frame (on the inflated surface)."""
    geom: np.ndarray
    """(M,) geom index."""
    inflation: float
    spacing: float


@lru_cache(maxsize=4)
def dense_body(spacing: float = SMPL_VERTEX_SPACING, volume: float = SMPL_BODY_VOLUME) -> DenseBody:
    from baselines.summon.body_geometry import local_samples

    d = inflation_for_volume(volume)
    samples = local_samples(spacing)
    return DenseBody(samples.points + d * samples.normals, samples.geom, d, spacing)


def dense_non_collision_per_frame(qpos: np.ndarray, placed: list[tuple[ObjectSpec, Placement]],
                                  body: DenseBody | None = None) -> np.ndarray:
    """Per-frame non-collision score (T,) on the inflated, densely sampled body (the faithful score)."""
    from baselines.summon.sdf import body_primitives, merged_body_sdf_per_frame
    from inferact.character.kinematics import geom_poses

    body = body or dense_body()
    pos, mat = geom_poses(qpos)
    scores = []
    for f0 in range(0, len(qpos), FRAME_CHUNK):
        p, m = pos[f0:f0 + FRAME_CHUNK], mat[f0:f0 + FRAME_CHUNK]
        points = np.einsum("tmij,mj->tmi", m[:, body.geom], body.points) + p[:, body.geom]
        # on the merged inflated body's surface: not inside another inflated geom (2 mm tolerance)
        others = merged_body_sdf_per_frame(points, body_primitives(p, m), exclude_geom=body.geom)
        valid = others > body.inflation - 2e-3
        inside = points_inside_objects(points, placed) & valid
        scores.append(1.0 - inside.sum(1) / np.maximum(valid.sum(1), 1))
    return np.concatenate(scores)
