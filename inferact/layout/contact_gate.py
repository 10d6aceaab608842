"""Generator returns over a hold window with the character-object contact gate (Eq. 2).

A hold window (``hold_steps`` control steps with one layout per env) contains several
episodes (auto-resets). Each episode k gets R_k = (1 - gamma) * sum_t gamma^t r_t, counted from
its first step in the window, multiplied by 1(sum_t c_t > 0) when the gate is on; the window's
R_track is the mean over its episodes (the one cut by the window's end included). The (1 - gamma)
factor keeps R_track in [0, 1] whatever gamma is, so the prior weight alpha has a fixed meaning.
Steps of an episode on another clip than the one the layout was sampled for (an auto-reset
draws a random clip) are left out: the layout was chosen for the window's clip only.
The accumulator is a pytree of (B,) arrays updated by a pure ``lax.scan`` over (T, B) steps, so
it runs on the device across training iterations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReturnAccumulator:
    """Per-env running sums of the current window, each (B,)."""

    seg_return: jax.Array
    """Discounted reward sum of the open episode."""
    seg_discount: jax.Array
    """gamma^k for the open episode's next counted step."""
    seg_contact: jax.Array
    """Contact steps of the open episode."""
    seg_steps: jax.Array
    """Counted steps of the open episode."""
    total: jax.Array
    """Sum of finished episodes' (gated) returns."""
    episodes: jax.Array
    """Finished episodes counted."""
    contact_steps: jax.Array
    """All counted steps with contact (for logs)."""
    steps: jax.Array
    """All counted steps."""


def empty_accumulator(num_envs: int) -> ReturnAccumulator:
    z = jnp.zeros((num_envs,), jnp.float32)
    return ReturnAccumulator(z, jnp.ones_like(z), z, z, z, z, z, z)


def contact_gate(returns: jax.Array, contact_sums: jax.Array) -> jax.Array:
    """Eq. (2)'s multiplier: ``returns`` where the episode had contact, else 0."""
    return jnp.where(contact_sums > 0, returns, 0.0)


def _close(acc: ReturnAccumulator, ended: jax.Array, discount: float, use_gate: bool) -> ReturnAccumulator:
    has = ended & (acc.seg_steps > 0)
    value = (1.0 - discount) * acc.seg_return
    if use_gate:
        value = contact_gate(value, acc.seg_contact)
    keep = 1.0 - ended.astype(jnp.float32)
    return acc.replace(
        total=acc.total + jnp.where(has, value, 0.0),
        episodes=acc.episodes + has.astype(jnp.float32),
        seg_return=acc.seg_return * keep,
        seg_discount=jnp.where(ended, 1.0, acc.seg_discount),
        seg_contact=acc.seg_contact * keep,
        seg_steps=acc.seg_steps * keep,
    )


def close_episodes(acc: ReturnAccumulator, discount: float, use_gate: bool) -> ReturnAccumulator:
    """End every env's open episode here (counted like an auto-reset's): the envs are about to be reset."""
    return _close(acc, jnp.ones_like(acc.seg_steps, bool), discount, use_gate)


def accumulate(acc: ReturnAccumulator, reward, done, contact, counted, discount: float, use_gate: bool) -> ReturnAccumulator:
    """Add (T, B) steps: ``reward``, ``done`` (episode ended after the step), ``contact`` (c_t), ``counted``
    (the step belongs to the window's clip)."""

    def step(acc, xs):
        r, d, c, ok = xs
        okf = ok.astype(jnp.float32)
        cf = (c > 0).astype(jnp.float32) * okf
        acc = acc.replace(
            seg_return=acc.seg_return + okf * acc.seg_discount * r,
            seg_discount=jnp.where(ok, acc.seg_discount * discount, acc.seg_discount),
            seg_contact=acc.seg_contact + cf,
            seg_steps=acc.seg_steps + okf,
            contact_steps=acc.contact_steps + cf,
            steps=acc.steps + okf,
        )
        return _close(acc, d > 0, discount, use_gate), None

    acc, _ = jax.lax.scan(step, acc, (reward, done, contact, counted))
    return acc


def window_returns(acc: ReturnAccumulator, discount: float, use_gate: bool) -> tuple[jax.Array, ReturnAccumulator]:
    """Close the open episodes and return (R_track per env (B,), the closed accumulator).

    An env with no counted step in the window gets 0 (nothing the layout could be credited with)."""
    acc = _close(acc, jnp.ones_like(acc.seg_steps, bool), discount, use_gate)
    return jnp.where(acc.episodes > 0, acc.total / jnp.maximum(acc.episodes, 1.0), 0.0), acc
