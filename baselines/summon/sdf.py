"""Signed distance of the merged humanoid body over a whole motion (negative inside).

Each collision primitive has an analytic SDF (a sphere is a capsule of zero length); the
merged body over the motion is the minimum over geoms and frames, as SUMMON merges the
human meshes of all frames. For the placement search the field is sampled once on a
voxel grid around a contact cluster and read back by trilinear interpolation (JAX,
differentiable), so scoring thousands of object poses costs lookups, not primitives.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from baselines.summon.body_geometry import KIND_BOX, geom_table


class BodyPrimitives(NamedTuple):
    """The humanoid's geoms posed over T frames, split into round (sphere / capsule) and box primitives."""

    seg_a: np.ndarray  # (T, Gc, 3) capsule segment start (sphere: its centre)
    seg_b: np.ndarray  # (T, Gc, 3) capsule segment end
    radius: np.ndarray  # (Gc,)
    box_center: np.ndarray  # (T, Gb, 3)
    box_rot: np.ndarray  # (T, Gb, 3, 3) box axes as columns
    box_half: np.ndarray  # (Gb, 3)
    round_geoms: np.ndarray  # (Gc,) geom indices of the round primitives
    box_geoms: np.ndarray  # (Gb,) geom indices of the boxes


def body_primitives(geom_pos: np.ndarray, geom_mat: np.ndarray) -> BodyPrimitives:
    """Primitives from geom poses (T, G, 3), (T, G, 3, 3) as returned by ``kinematics.geom_poses``."""
    t = geom_table()
    rnd = np.flatnonzero(t.kind != KIND_BOX)
    box = np.flatnonzero(t.kind == KIND_BOX)
    axis = geom_mat[:, rnd][..., :, 2] * t.half_length[rnd, None]  # capsules lie along their local z
    c = geom_pos[:, rnd]
    return BodyPrimitives(c - axis, c + axis, t.radius[rnd], geom_pos[:, box], geom_mat[:, box], t.half_size[box], rnd, box)


def select_frames(prims: BodyPrimitives, frames: np.ndarray) -> BodyPrimitives:
    return prims._replace(
        seg_a=prims.seg_a[frames], seg_b=prims.seg_b[frames], box_center=prims.box_center[frames], box_rot=prims.box_rot[frames]
    )


def capsule_sdf(p, a, b, r):
    """SDF of capsules: points p (..., 3) against segments a, b (..., 3) of radius r (broadcast)."""
    ab = b - a
    t = jnp.clip(jnp.sum((p - a) * ab, -1) / jnp.maximum(jnp.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
    return jnp.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - r


def box_sdf(p, center, rot, half):
    """SDF of oriented boxes: rot (..., 3, 3) has the box axes as columns, half (..., 3) its half extents."""
    q = jnp.abs(jnp.einsum("...ji,...j->...i", rot, p - center)) - half
    outside = jnp.linalg.norm(jnp.maximum(q, 0.0), axis=-1)
    return outside + jnp.minimum(jnp.max(q, -1), 0.0)


def _frame_sdf(px, py, pz, seg_a, seg_b, radius, box_center, box_rot, box_half, skip_round=None, skip_box=None):
    """Merged SDF of one frame's geoms at points given as coordinate arrays px, py, pz (same shape).

    Unrolled over the (few) geoms with scalar-coordinate arithmetic: XLA fuses each geom into
    one elementwise loop, about 100x faster on CPU than broadcasting (N, G, 3) arrays.
    ``skip_round`` (..., Gc) / ``skip_box`` (..., Gb) bool masks drop a geom for some points.
    """
    out = jnp.full(px.shape, jnp.inf, px.dtype)
    for g in range(seg_a.shape[0]):
        abx, aby, abz = seg_b[g, 0] - seg_a[g, 0], seg_b[g, 1] - seg_a[g, 1], seg_b[g, 2] - seg_a[g, 2]
        inv = 1.0 / jnp.maximum(abx * abx + aby * aby + abz * abz, 1e-12)
        dx, dy, dz = px - seg_a[g, 0], py - seg_a[g, 1], pz - seg_a[g, 2]
        t = jnp.clip((dx * abx + dy * aby + dz * abz) * inv, 0.0, 1.0)
        ex, ey, ez = dx - t * abx, dy - t * aby, dz - t * abz
        d = jnp.sqrt(ex * ex + ey * ey + ez * ez) - radius[g]
        out = jnp.minimum(out, d if skip_round is None else jnp.where(skip_round[..., g], jnp.inf, d))
    for g in range(box_center.shape[0]):
        dx, dy, dz = px - box_center[g, 0], py - box_center[g, 1], pz - box_center[g, 2]
        q = [jnp.abs(dx * box_rot[g, 0, i] + dy * box_rot[g, 1, i] + dz * box_rot[g, 2, i]) - box_half[g, i] for i in range(3)]
        outside = jnp.sqrt(sum(jnp.maximum(qi, 0.0) ** 2 for qi in q))
        d = outside + jnp.minimum(jnp.maximum(jnp.maximum(q[0], q[1]), q[2]), 0.0)
        out = jnp.minimum(out, d if skip_box is None else jnp.where(skip_box[..., g], jnp.inf, d))
    return out


@jax.jit
def _per_frame_excluding(points, seg_a, seg_b, radius, box_center, box_rot, box_half, own_round, own_box):
    def one(x):
        p, a, b, bc, br = x
        return _frame_sdf(p[:, 0], p[:, 1], p[:, 2], a, b, radius, bc, br, box_half, own_round, own_box)

    return jax.lax.map(one, (points, seg_a, seg_b, box_center, box_rot))


def merged_body_sdf_per_frame(points: np.ndarray, prims: BodyPrimitives, exclude_geom: np.ndarray | None = None) -> np.ndarray:
    """SDF (T, M) of each frame's points (T, M, 3) to that frame's body, optionally ignoring each point's own geom."""
    M = points.shape[1]
    if exclude_geom is None:
        own_round = np.zeros((M, len(prims.round_geoms)), bool)
        own_box = np.zeros((M, len(prims.box_geoms)), bool)
    else:
        own_round = exclude_geom[:, None] == prims.round_geoms[None]
        own_box = exclude_geom[:, None] == prims.box_geoms[None]
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    out = _per_frame_excluding(
        f(points), f(prims.seg_a), f(prims.seg_b), f(prims.radius), f(prims.box_center), f(prims.box_rot), f(prims.box_half),
        jnp.asarray(own_round), jnp.asarray(own_box),
    )
    return np.asarray(out)


@jax.jit
def _merged_min(points, seg_a, seg_b, radius, box_center, box_rot, box_half):
    px, py, pz = points[:, 0], points[:, 1], points[:, 2]

    def step(carry, frame):
        a, b, bc, br = frame
        return jnp.minimum(carry, _frame_sdf(px, py, pz, a, b, radius, bc, br, box_half)), None

    init = jnp.full(points.shape[:1], jnp.inf, points.dtype)
    return jax.lax.scan(step, init, (seg_a, seg_b, box_center, box_rot))[0]


NODE_CHUNK = 32768
FRAME_CHUNK = 32


def merged_body_sdf(points: np.ndarray, prims: BodyPrimitives) -> np.ndarray:
    """Exact SDF (N,) of points (N, 3) to the union of the body over all frames of ``prims``.

    Evaluated in fixed blocks of points and frames (the last ones padded by repetition), so one
    compiled program serves every motion and grid size.
    """
    N, T = len(points), prims.seg_a.shape[0]
    out = np.full(N, np.inf, np.float32)
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    radius, box_half = f(prims.radius), f(prims.box_half)
    for f0 in range(0, T, FRAME_CHUNK):
        idx = np.minimum(np.arange(f0, f0 + FRAME_CHUNK), T - 1)
        a, b, bc, br = f(prims.seg_a[idx]), f(prims.seg_b[idx]), f(prims.box_center[idx]), f(prims.box_rot[idx])
        for n0 in range(0, N, NODE_CHUNK):
            block = points[n0 : n0 + NODE_CHUNK]
            padded = np.zeros((NODE_CHUNK if N > NODE_CHUNK else _bucket(len(block)), 3), np.float32)
            padded[: len(block)] = block
            d = np.asarray(_merged_min(jnp.asarray(padded), a, b, radius, bc, br, box_half))[: len(block)]
            out[n0 : n0 + len(block)] = np.minimum(out[n0 : n0 + len(block)], d)
    return out


def _bucket(n: int) -> int:
    return max(256, 1 << int(np.ceil(np.log2(max(n, 1)))))


class SDFGrid(NamedTuple):
    """A signed distance field sampled on a regular grid (a JAX pytree, usable inside jit)."""

    values: jax.Array  # (nx, ny, nz)
    origin: jax.Array  # (3,) world position of node (0, 0, 0)
    voxel: jax.Array  # () node spacing, metres
    outside: jax.Array  # () value returned outside the grid (the truncation distance)


def keyframes(body_pos: np.ndarray, min_motion: float = 0.02) -> np.ndarray:
    """Indices of frames where some body moved more than ``min_motion`` m since the last kept frame."""
    keep, last = [0], body_pos[0]
    for t in range(1, len(body_pos)):
        if np.abs(body_pos[t] - last).max() > min_motion:
            keep.append(t)
            last = body_pos[t]
    if keep[-1] != len(body_pos) - 1:
        keep.append(len(body_pos) - 1)
    return np.array(keep)


def body_sdf_grid(prims: BodyPrimitives, lo: np.ndarray, hi: np.ndarray, voxel: float = 0.04, truncation: float = 0.2) -> SDFGrid:
    """Sample the merged-body SDF on the box [lo, hi]; frames whose body is farther than ``truncation`` are skipped.

    Values are clipped at ``truncation``: only negative values (penetration) and values
    near zero (their gradient) matter to the placement loss.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    shape = np.maximum(np.ceil((hi - lo) / voxel).astype(int) + 1, 2)
    # frames whose body bounding box comes within the truncation distance of the grid box
    ends = np.concatenate([prims.seg_a, prims.seg_b], 1)
    r = prims.radius.max()
    box_r = np.linalg.norm(prims.box_half, axis=-1).max() if len(prims.box_half) else 0.0
    fmin = np.minimum(ends.min(1) - r, prims.box_center.min(1) - box_r)
    fmax = np.maximum(ends.max(1) + r, prims.box_center.max(1) + box_r)
    near = np.all((fmin < hi + truncation) & (fmax > lo - truncation), axis=1)
    values = np.full(tuple(shape), truncation, np.float32)
    if near.any():
        axes = [lo[i] + voxel * np.arange(shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        values = np.minimum(merged_body_sdf(nodes, select_frames(prims, np.flatnonzero(near))), truncation)
        values = values.reshape(tuple(shape)).astype(np.float32)
    return SDFGrid(jnp.asarray(values), jnp.asarray(lo, jnp.float32), jnp.float32(voxel), jnp.float32(truncation))


def query_sdf(grid: SDFGrid, points: jax.Array) -> jax.Array:
    """Trilinear SDF at points (..., 3); ``grid.outside`` beyond the grid. Pure, jittable, differentiable."""
    shape = jnp.array(grid.values.shape)
    u = (points - grid.origin) / grid.voxel
    inside = jnp.all((u >= 0) & (u <= shape - 1), axis=-1)
    u = jnp.clip(u, 0.0, shape - 1.0001)
    i0 = jnp.floor(u).astype(jnp.int32)
    w = u - i0
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                v = grid.values[i0[..., 0] + dx, i0[..., 1] + dy, i0[..., 2] + dz]
                wx = w[..., 0] if dx else 1 - w[..., 0]
                wy = w[..., 1] if dy else 1 - w[..., 1]
                wz = w[..., 2] if dz else 1 - w[..., 2]
                out = out + v * wx * wy * wz
    return jnp.where(inside, out, grid.outside)
