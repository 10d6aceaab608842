"""Running mean / standard deviation of observations: brax's acme running statistics.

The state is :class:`brax.training.acme.running_statistics.RunningStatisticsState`
(batched Welford updates, so the statistics equal numpy's mean/var with ddof=0
over everything seen so far, whatever the batching). What this module adds:
rows with a non-finite value are given weight 0 AND zeroed before brax sees them
(brax multiplies by the weight, and NaN * 0 is NaN), and a batch with no finite
row leaves the state as it was. The network decides which columns to read
normalised (object indices never are).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics

NormalizerState = running_statistics.RunningStatisticsState
"""Statistics of every observation column seen so far (mean, std, count, summed_variance)."""

MIN_STD = 1e-4
"""Near-constant columns are divided by this instead of ~0."""


def init_normalizer(dim: int) -> NormalizerState:
    """Empty statistics: normalise() is the identity (mean 0, std 1) until updated."""
    state = running_statistics.init_state(jnp.zeros((dim,), jnp.float32))
    # An array, not brax's default Python float, so a checkpoint of a fresh state and of a
    # trained one (where jit has turned it into float32) have the same leaf dtypes.
    return state.replace(std_eps=jnp.zeros((), jnp.float32))


def normalizer_count(state: NormalizerState) -> jax.Array:
    """Number of samples merged so far (float32 scalar)."""
    return jnp.float32(state.count.hi) * jnp.float32(2.0 ** 32) + jnp.float32(state.count.lo)


def update_normalizer(state: NormalizerState, batch: jax.Array) -> NormalizerState:
    """Merge a batch of shape (..., D) (all leading axes are samples).

    Rows with any non-finite value are left out, so one blown-up env cannot
    poison the statistics for the rest of training.
    """
    x = jnp.reshape(batch, (-1, state.mean.shape[-1])).astype(jnp.float32)
    finite = jnp.all(jnp.isfinite(x), axis=-1)
    x = jnp.where(finite[:, None], x, 0.0)
    new = running_statistics.update(state, x, weights=finite.astype(jnp.float32), std_min_value=MIN_STD)
    return jax.tree_util.tree_map(lambda n, o: jnp.where(jnp.any(finite), n, o), new, state)


def normalizer_variance(state: NormalizerState) -> jax.Array:
    """Population variance per column (1 before any update)."""
    count = normalizer_count(state)
    return jnp.where(count > 0, state.summed_variance / jnp.maximum(count, 1.0), 1.0)


def normalize(state: NormalizerState, x: jax.Array, clip: float = 5.0) -> jax.Array:
    """(x - mean) / std, clipped to +-clip; std is at least :data:`MIN_STD`."""
    return running_statistics.normalize(x, state, max_abs_value=clip)
