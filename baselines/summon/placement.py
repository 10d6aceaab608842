"""SUMMON's object placement for one contact cluster, as published, vectorised in JAX.

The object may only turn about z and slide in x, y (its base stays on the floor). A pose
(x, y, yaw) is scored by

    loss = w_c * mean_i min_j |c_i - o_j|^2  +  sum_j min(sdf_body(o_j), 0)^2

with c_i the cluster's contact points, o_j points sampled on the object's proxy-box
surfaces and sdf_body the merged-body SDF over the motion. A grid search (yaw every 10°,
11 x 11 centres around the cluster) picks the start of an Adam refinement (lr 0.003,
200 steps) that keeps its best iterate; every candidate object is fitted the same way and
the lowest loss wins. Grid search and refinement of all candidates run in one jit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax

from baselines.summon.sdf import SDFGrid, query_sdf
from inferact.scene.types import ObjectSpec


@dataclass(frozen=True)
class PlacementConfig:
    """Search and loss settings (defaults are the published ones where the paper gives them)."""

    contact_weight: float = 100.0
    """Weight of the contact loss against the penetration loss (published: 100)."""
    yaw_step_deg: float = 10.0
    """Yaw grid step in degrees (published: 10, i.e. 36 yaws)."""
    grid_size: int = 11
    """Centres per axis of the translation grid (published: 11 x 11)."""
    grid_span: float = 0.5
    """Half-width (metres) of the centre grid around the cluster centroid. It is widened to half
    the object's longest footprint side so that every part of a large object (a sofa's end seat,
    a bed's foot) can be brought over the contacts."""
    grid_contact_points: int = 64
    """The grid stage scores poses with an even subsample of at most this many contact points (the
    contact loss is a mean, so a subsample estimates it well); refinement uses all of them."""
    lr: float = 0.003
    """Adam learning rate (published: 0.003)."""
    steps: int = 200
    """Adam steps from the best grid pose (published: 200); the best iterate is kept."""
    object_points: int = 1024
    """Surface points sampled per object (the same count for every object so candidates batch).
    A sparser sample for the grid stage was tried and picks wrong basins: snug objects need the
    contact loss at full density to rank nearby poses."""


@dataclass(frozen=True)
class CandidateFit:
    """The best pose found for one candidate object on one cluster."""

    object: str
    x: float
    y: float
    yaw: float
    loss: float
    contact_loss: float
    penetration_loss: float
    grid_loss: float
    """Loss of the best grid pose, before refinement."""


def _face_grid(center, half, axis, sign, spacing):
    u, v = [a for a in range(3) if a != axis]
    nu = max(1, int(np.ceil(2 * half[u] / spacing)))
    nv = max(1, int(np.ceil(2 * half[v] / spacing)))
    gu = -half[u] + (np.arange(nu) + 0.5) * (2 * half[u] / nu)
    gv = -half[v] + (np.arange(nv) + 0.5) * (2 * half[v] / nv)
    U, V = np.meshgrid(gu, gv, indexing="ij")
    p = np.zeros((U.size, 3))
    p[:, u], p[:, v], p[:, axis] = U.ravel(), V.ravel(), sign * half[axis]
    return p + center


def object_surface_points(spec: ObjectSpec, n: int) -> np.ndarray:
    """``n`` points (object frame) spread evenly over the exposed surface of the proxy boxes.

    Faces resting on the floor and patches buried inside another box of the union are left
    out; the count is made exactly ``n`` (even subsample) so objects batch together.
    """
    centers = np.array([b.center for b in spec.boxes], float)
    halves = np.array([b.half_size for b in spec.boxes], float)
    area = sum(2 * (h[0] * h[1] + h[1] * h[2] + h[0] * h[2]) for h in halves) * 4
    spacing = np.sqrt(area / n)
    for _ in range(8):
        pts = np.concatenate(
            [_face_grid(c, h, ax, s, spacing) for c, h in zip(centers, halves) for ax in range(3) for s in (-1.0, 1.0)]
        )
        local = np.abs(pts[:, None] - centers[None]) - halves[None]  # (P, B, 3)
        buried = np.any(np.all(local < -1e-3, axis=-1), axis=1)
        pts = pts[~buried & (pts[:, 2] > 1e-3)]
        if len(pts) >= n:
            return pts[np.linspace(0, len(pts) - 1, n).astype(int)]
        spacing *= 0.9 * np.sqrt(max(len(pts), 1) / n)
    raise ValueError(f"object {spec.name!r}: could not sample {n} surface points")


def _rot_xy(yaw):
    return jnp.cos(yaw), jnp.sin(yaw)


def pose_loss(params, contact, cmask, obj_pts, grid: SDFGrid, contact_weight):
    """(total, contact loss, penetration loss) of one pose params = (x, y, yaw). Pure and differentiable."""
    x, y, yaw = params[0], params[1], params[2]
    c, s = _rot_xy(yaw)
    d = contact - jnp.stack([x, y, 0.0])
    local = jnp.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], -1)  # contacts in the object frame
    # written out per coordinate (not as a matmul) so XLA fuses it with the min: no (P, N) buffer
    d2 = sum((local[:, i, None] - obj_pts[None, :, i]) ** 2 for i in range(3))
    nearest = d2.min(-1)
    contact_loss = jnp.sum(nearest * cmask) / jnp.maximum(cmask.sum(), 1.0)
    world = jnp.stack([c * obj_pts[:, 0] - s * obj_pts[:, 1] + x, s * obj_pts[:, 0] + c * obj_pts[:, 1] + y, obj_pts[:, 2]], -1)
    pen = jnp.sum(jnp.minimum(query_sdf(grid, world), 0.0) ** 2)
    return contact_weight * contact_loss + pen, contact_loss, pen


@partial(jax.jit, static_argnames=("steps",))
def _fit_all(contact, cmask, grid_contact, grid_cmask, obj_pts, spans, grid, yaws, offsets, contact_weight, lr, *, steps):
    centroid = jnp.sum(contact[:, :2] * cmask[:, None], 0) / jnp.maximum(cmask.sum(), 1.0)
    loss_fn = lambda p, o: pose_loss(p, contact, cmask, o, grid, contact_weight)  # noqa: E731
    grid_loss_fn = lambda p, o: pose_loss(p, grid_contact, grid_cmask, o, grid, contact_weight)  # noqa: E731

    def grid_search(args):
        o, span = args
        centres = centroid + offsets * span  # (K, 2)

        def per_yaw(yaw):
            poses = jnp.concatenate([centres, jnp.full((centres.shape[0], 1), yaw)], -1)
            return jax.vmap(lambda p: grid_loss_fn(p, o)[0])(poses)

        losses = jax.lax.map(per_yaw, yaws)  # (Y, K)
        best = jnp.argmin(losses)
        yi, ki = best // losses.shape[1], best % losses.shape[1]
        return jnp.concatenate([centres[ki], yaws[yi][None]]), losses[yi, ki]

    start, grid_loss = jax.lax.map(grid_search, (obj_pts, spans))  # (C, 3), (C,)
    opt = optax.adam(lr)

    def refine(p0, o):
        total = lambda p: loss_fn(p, o)[0]  # noqa: E731
        value_grad = jax.value_and_grad(total)

        def step(carry, _):
            p, state, best_p, best_l = carry
            l, g = value_grad(p)
            better = l < best_l
            best_p, best_l = jnp.where(better, p, best_p), jnp.where(better, l, best_l)
            upd, state = opt.update(g, state, p)
            return (optax.apply_updates(p, upd), state, best_p, best_l), None

        carry = (p0, opt.init(p0), p0, jnp.inf)
        p, _, best_p, best_l = jax.lax.scan(step, carry, None, length=steps)[0]
        last = total(p)  # the iterate after the final update is a candidate too
        best_p = jnp.where(last < best_l, p, best_p)
        return best_p, loss_fn(best_p, o)

    best_p, (loss, cl, pl) = jax.vmap(refine)(start, obj_pts)
    return best_p, loss, cl, pl, grid_loss


def _bucket(n: int) -> int:
    """Pad sizes to powers of two (at least 32) so few shapes get compiled."""
    return max(32, 1 << int(np.ceil(np.log2(max(n, 1)))))


def _padded(points: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Points padded to ``size`` rows (padding on the centroid) and their 0/1 mask."""
    out = np.repeat(points.mean(0, keepdims=True), size, 0).astype(np.float32)
    out[: len(points)] = points
    mask = np.zeros(size, np.float32)
    mask[: len(points)] = 1.0
    return out, mask


def search_span(spec: ObjectSpec, config: PlacementConfig) -> float:
    return max(config.grid_span, 0.5 * max(spec.footprint))


def fit_cluster(contact: np.ndarray, grid: SDFGrid, specs: list[ObjectSpec], config: PlacementConfig = PlacementConfig()) -> list[CandidateFit]:
    """Fit every candidate object to one cluster of contact points (P, 3); returns one fit per candidate, in order."""
    padded, mask = _padded(contact, _bucket(len(contact)))
    sub = contact[np.linspace(0, len(contact) - 1, min(len(contact), config.grid_contact_points)).astype(int)]
    grid_padded, grid_mask = _padded(sub, _bucket(config.grid_contact_points))
    obj = np.stack([object_surface_points(s, config.object_points) for s in specs]).astype(np.float32)
    spans = np.array([search_span(s, config) for s in specs], np.float32)
    yaws = np.deg2rad(np.arange(0.0, 360.0, config.yaw_step_deg)).astype(np.float32)
    g = np.linspace(-1.0, 1.0, config.grid_size)
    offsets = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2).astype(np.float32)
    best_p, loss, cl, pl, gl = jax.device_get(
        _fit_all(
            jnp.asarray(padded), jnp.asarray(mask), jnp.asarray(grid_padded), jnp.asarray(grid_mask), jnp.asarray(obj), jnp.asarray(spans), grid, jnp.asarray(yaws),
            jnp.asarray(offsets), jnp.float32(config.contact_weight), jnp.float32(config.lr), steps=config.steps,
        )
    )
    fits = []
    for i, s in enumerate(specs):
        yaw = float((best_p[i, 2] + np.pi) % (2 * np.pi) - np.pi)
        fits.append(CandidateFit(s.name, float(best_p[i, 0]), float(best_p[i, 1]), yaw, float(loss[i]), float(cl[i]), float(pl[i]), float(gl[i])))
    return fits
