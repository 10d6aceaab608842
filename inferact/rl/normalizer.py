"""Running mean / standard deviation of observations (pure, jit-friendly).

Batches are merged with Chan et al.'s parallel update, so the statistics equal
numpy's mean/var (ddof=0) over everything seen so far, whatever the batching.
The network decides which columns to read normalised (object indices never are).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class NormalizerState:
    """Statistics of every observation column seen so far."""

    count: jax.Array
    """Number of samples merged (float32 scalar)."""
    mean: jax.Array
    """Per-column mean, shape (D,)."""
    m2: jax.Array
    """Per-column sum of squared deviations from the mean, shape (D,)."""


def init_normalizer(dim: int) -> NormalizerState:
    """Empty statistics: normalise() is the identity (mean 0, std 1) until updated."""
    return NormalizerState(
        count=jnp.zeros((), jnp.float32),
        mean=jnp.zeros((dim,), jnp.float32),
        m2=jnp.zeros((dim,), jnp.float32),
    )


def update_normalizer(state: NormalizerState, batch: jax.Array) -> NormalizerState:
    """Merge a batch of shape (..., D) (all leading axes are samples).

    Rows with any non-finite value are left out, so one blown-up env cannot
    poison the statistics for the rest of training.
    """
    x = jnp.reshape(batch, (-1, state.mean.shape[-1])).astype(jnp.float32)
    w = jnp.all(jnp.isfinite(x), axis=-1).astype(jnp.float32)[:, None]
    x = jnp.where(w > 0, x, 0.0)
    n = jnp.sum(w[:, 0])
    batch_mean = jnp.sum(w * x, axis=0) / jnp.maximum(n, 1.0)
    batch_m2 = jnp.sum(w * jnp.square(x - batch_mean), axis=0)
    total = state.count + n
    delta = batch_mean - state.mean
    mean = state.mean + delta * (n / jnp.maximum(total, 1.0))
    m2 = state.m2 + batch_m2 + jnp.square(delta) * (state.count * n / jnp.maximum(total, 1.0))
    return NormalizerState(count=total, mean=mean, m2=m2)


def normalizer_variance(state: NormalizerState) -> jax.Array:
    """Population variance per column (1 before any update)."""
    return jnp.where(state.count > 0, state.m2 / jnp.maximum(state.count, 1.0), 1.0)


def normalize(state: NormalizerState, x: jax.Array, clip: float = 5.0, min_std: float = 1e-4) -> jax.Array:
    """(x - mean) / std, clipped to +-clip; near-constant columns use ``min_std``."""
    std = jnp.maximum(jnp.sqrt(normalizer_variance(state)), min_std)
    return jnp.clip((x - state.mean) / std, -clip, clip)
