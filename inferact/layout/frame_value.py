"""The frame value network V_phi(p_t, c_t) (Eq. 3) and pseudo contact labels (Eq. 4).

Pose query p_t: a canonical feature of the *reference* frame with the pelvis translation removed:
the root rotation as 6D (first two columns of its matrix), the 28 hinge angles, and the other 14
bodies' positions relative to the pelvis (world axes). Contact query c_t in {0, 1} is appended.

Training data are the controller's own rollouts: for the step scored against reference frame f
with contact flag c_t, the target is r_t + gamma V_hat(s_{t+1}) from the controller's critic. Since
the input (f, c) is discrete, the samples are kept as per-(frame, c) target sums and counts
(:class:`FrameTargets`); the count-weighted squared error to the per-cell mean equals Eq. (3)'s mean
squared error over every collected sample up to a constant, at a fixed cost per round however many
samples were collected.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from inferact.layout.generator import _mlp_init, mlp_apply


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def pose_features(qpos: np.ndarray, body_pos: np.ndarray) -> np.ndarray:
    """(F, 6 + 28 + 42) canonical pose features of reference frames (qpos (F, 35), body_pos (F, 15, 3))."""
    qpos, body_pos = np.asarray(qpos, np.float64), np.asarray(body_pos, np.float64)
    rot = _quat_to_matrix(qpos[:, 3:7])
    six_d = rot[:, :, :2].reshape(len(qpos), 6)
    relative = (body_pos[:, 1:] - body_pos[:, :1]).reshape(len(qpos), -1)
    return np.concatenate([six_d, qpos[:, 7:], relative], axis=1).astype(np.float32)


def init_frame_value(key: jax.Array, feature_dim: int, hidden_sizes) -> list[dict]:
    return _mlp_init(key, [feature_dim + 1, *[int(h) for h in hidden_sizes], 1])


def frame_value(params: list[dict], features: jax.Array, contact) -> jax.Array:
    """V_phi(p, c) for features (F, D) and contact queries (F,) or a scalar."""
    c = jnp.broadcast_to(jnp.asarray(contact, jnp.float32), features.shape[:1])
    return mlp_apply(params, jnp.concatenate([features, c[:, None]], axis=-1))[:, 0]


def pseudo_labels(v_contact: np.ndarray, v_free: np.ndarray) -> np.ndarray:
    """Eq. (4): c_hat_t = 1(V(p_t, 1) - V(p_t, 0) > 0)."""
    return (np.asarray(v_contact) - np.asarray(v_free)) > 0


@struct.dataclass
class FrameTargets:
    """Collected Eq. (3) targets per (library frame row, c): sums and counts, (F, 2) each."""

    sums: jax.Array
    counts: jax.Array


def empty_targets(num_rows: int) -> FrameTargets:
    return FrameTargets(jnp.zeros((num_rows, 2), jnp.float32), jnp.zeros((num_rows, 2), jnp.float32))


def add_targets(table: FrameTargets, rows: jax.Array, contact: jax.Array, targets: jax.Array, weight: jax.Array) -> FrameTargets:
    """Scatter-add samples (any shape, flattened); ``weight`` 0 drops a sample (e.g. a NaN reset)."""
    rows, c = rows.reshape(-1), (contact.reshape(-1) > 0).astype(jnp.int32)
    w = weight.reshape(-1).astype(jnp.float32)
    t = jnp.where(w > 0, targets.reshape(-1), 0.0)
    return FrameTargets(table.sums.at[rows, c].add(w * t), table.counts.at[rows, c].add(w))


def td_targets(reward, values, bootstrap_value, done, truncation, discount: float) -> jax.Array:
    """(T, B) r_t + gamma V_hat(s_{t+1}) from the critic's values of a rollout.

    After a failure the next state's value is 0; after a time-limit end s_{t+1} is gone
    (auto-reset), so V_hat(s_t) stands in for it."""
    next_values = jnp.concatenate([values[1:], bootstrap_value[None]], axis=0)
    termination = done * (1.0 - truncation)
    nxt = jnp.where(truncation > 0, values, (1.0 - termination) * next_values)
    return reward + discount * nxt


def frame_value_loss(params, features: jax.Array, table: FrameTargets) -> jax.Array:
    """Count-weighted mean of (V_phi(p, c) - mean target(p, c))^2 over all cells with samples."""
    mean = table.sums / jnp.maximum(table.counts, 1e-6)
    v = jnp.stack([frame_value(params, features, 0.0), frame_value(params, features, 1.0)], axis=-1)
    return jnp.sum(table.counts * jnp.square(v - mean)) / jnp.maximum(jnp.sum(table.counts), 1e-6)


def make_frame_value_trainer(learning_rate: float, steps: int):
    """Jitted ``(params, opt_state, features, table) -> (params, opt_state, final loss)``: ``steps`` Adam steps."""
    opt = optax.adam(learning_rate)
    grad = jax.value_and_grad(frame_value_loss)

    @jax.jit
    def train(params, opt_state, features, table):
        def body(carry, _):
            p, s = carry
            loss, g = grad(p, features, table)
            updates, s = opt.update(g, s, p)
            return (optax.apply_updates(p, updates), s), loss

        (params, opt_state), losses = jax.lax.scan(body, (params, opt_state), None, length=steps)
        return params, opt_state, losses[-1]

    return opt, train


def decay_targets(table: FrameTargets, decay: float) -> FrameTargets:
    """Down-weight old samples (counts and sums alike, so the per-cell means are unchanged)."""
    return FrameTargets(table.sums * decay, table.counts * decay)
