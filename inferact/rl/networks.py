"""Policy and critic of the motion-imitation controller (flax linen).

Both read ``obs = concat(s^H, s^R, slots)``: s^H and s^R (and the slots'
placements) go in normalised; each slot's object index goes through an
embedding with one extra row for empty slots (index -1) and its placement
(x, y, yaw) through a linear layer, 128-D each (paper, Implementation Details).
The policy is a Gaussian with a fixed diagonal standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from inferact.errors import require
from inferact.rl.config import NetworkConfig
from inferact.rl.normalizer import NormalizerState, normalize

_ACTIVATIONS = {"relu": nn.relu, "elu": nn.elu, "tanh": jnp.tanh, "silu": nn.silu}


def object_rows(index: jax.Array, num_objects: int) -> jax.Array:
    """Embedding row of each slot's object index: -1 (or any negative) is the empty
    row ``num_objects``; indices past the catalogue are clamped (envs validate ids)."""
    idx = jnp.round(index).astype(jnp.int32)
    return jnp.where(idx < 0, num_objects, jnp.minimum(idx, num_objects - 1))


class ObservationEncoder(nn.Module):
    """Flat features plus, per slot, [object embedding, placement projection]."""

    config: NetworkConfig

    @nn.compact
    def __call__(self, obs_normalised: jax.Array, obs_raw: jax.Array) -> jax.Array:
        cfg = self.config
        parts = [obs_normalised[..., : cfg.flat_dim]]
        if cfg.num_slots:
            batch = obs_raw.shape[:-1]
            raw = obs_raw[..., cfg.flat_dim:].reshape(*batch, cfg.num_slots, 4)
            norm = obs_normalised[..., cfg.flat_dim:].reshape(*batch, cfg.num_slots, 4)
            rows = object_rows(raw[..., 0], cfg.num_objects)
            embedded = nn.Embed(cfg.num_objects + 1, cfg.embed_dim, name="object_embed")(rows)
            placed = nn.Dense(cfg.embed_dim, name="placement")(norm[..., 1:])
            scene = jnp.concatenate([embedded, placed], axis=-1)
            parts.append(scene.reshape(*batch, cfg.num_slots * 2 * cfg.embed_dim))
        return jnp.concatenate(parts, axis=-1)


class MLPHead(nn.Module):
    """Encoder, hidden layers, linear output of width ``out_size``."""

    config: NetworkConfig
    out_size: int
    out_scale: float = 1.0
    out_bias: tuple[float, ...] = ()

    @nn.compact
    def __call__(self, obs_normalised: jax.Array, obs_raw: jax.Array) -> jax.Array:
        act = _ACTIVATIONS[self.config.activation]
        x = ObservationEncoder(self.config, name="encoder")(obs_normalised, obs_raw)
        for i, width in enumerate(self.config.hidden_sizes):
            x = act(nn.Dense(int(width), name=f"hidden_{i}")(x))
        init = nn.initializers.variance_scaling(self.out_scale, "fan_in", "truncated_normal")
        bias = jnp.asarray(self.out_bias, jnp.float32) if self.out_bias else None
        bias_init = (lambda *_: bias) if bias is not None else nn.initializers.zeros
        return nn.Dense(self.out_size, kernel_init=init, bias_init=bias_init, name="out")(x)


@struct.dataclass
class ModelParams:
    """Everything needed to run the policy or the critic on raw observations."""

    normalizer: NormalizerState
    policy: Any
    value: Any


@dataclass(frozen=True)
class PPONetworks:
    """The controller's two networks and the fixed-variance Gaussian.

    All methods are pure and accept any leading batch shape.
    """

    config: NetworkConfig
    observation_size: int
    action_size: int
    obs_clip: float = 5.0

    @property
    def policy_module(self) -> MLPHead:
        return MLPHead(self.config, self.action_size, self.config.policy_output_scale, tuple(self.config.action_bias_init))

    @property
    def value_module(self) -> MLPHead:
        return MLPHead(self.config, 1)

    @property
    def action_std(self) -> float:
        return float(self.config.action_std)

    def init(self, rng: jax.Array) -> tuple[Any, Any]:
        """Fresh (policy_params, value_params)."""
        k_pi, k_v = jax.random.split(rng)
        dummy = jnp.zeros((1, self.observation_size), jnp.float32)
        return (self.policy_module.init(k_pi, dummy, dummy)["params"],
                self.value_module.init(k_v, dummy, dummy)["params"])

    def _normalise(self, normalizer: NormalizerState, obs: jax.Array) -> jax.Array:
        return normalize(normalizer, obs, clip=self.obs_clip)

    def policy_mean(self, params: ModelParams, obs: jax.Array) -> jax.Array:
        """Mean action mu(s), shape (..., action_size)."""
        return self.policy_module.apply({"params": params.policy}, self._normalise(params.normalizer, obs), obs)

    def value_fn(self, params: ModelParams, obs: jax.Array) -> jax.Array:
        """Critic value V(s), shape (...)."""
        out = self.value_module.apply({"params": params.value}, self._normalise(params.normalizer, obs), obs)
        return out[..., 0]

    def log_prob(self, mean: jax.Array, action: jax.Array) -> jax.Array:
        """log N(action; mean, std^2 I) summed over action dims, shape (...)."""
        std = self.action_std
        z = (action - mean) / std
        per_dim = -0.5 * jnp.square(z) - math.log(std) - 0.5 * math.log(2.0 * math.pi)
        return jnp.sum(per_dim, axis=-1)

    def sample(self, mean: jax.Array, rng: jax.Array) -> jax.Array:
        """One draw from the policy Gaussian around ``mean``."""
        return mean + self.action_std * jax.random.normal(rng, mean.shape, mean.dtype)

    def entropy(self) -> float:
        """Entropy of the (constant) policy Gaussian."""
        return self.action_size * (0.5 * math.log(2.0 * math.pi * math.e) + math.log(self.action_std))


def make_ppo_networks(config: NetworkConfig, observation_size: int, action_size: int,
                      obs_clip: float = 5.0) -> PPONetworks:
    """Networks for an env, checking the observation layout first (before any compile)."""
    config.validate()
    require(int(action_size) >= 1, f"env action_size={action_size} must be >= 1")
    require(len(config.action_bias_init) in (0, int(action_size)),
            f"network action_bias_init has {len(config.action_bias_init)} values for {action_size} actions")
    require(config.observation_size == int(observation_size),
            f"network expects observations of length {config.observation_size} "
            f"(proprio {config.proprio_dim} + reference {config.ref_dim} + 4 x {config.num_slots} slots) "
            f"but the env gives {observation_size}; set network proprio_dim/ref_dim/num_slots to match the env")
    return PPONetworks(config, int(observation_size), int(action_size), float(obs_clip))


def make_inference_fn(networks: PPONetworks, deterministic: bool = True):
    """``act(params, obs, rng) -> action`` for evaluation/visualisation (pure, jittable):
    the mean action when ``deterministic``, else a draw from the policy Gaussian."""

    def act(params: ModelParams, obs: jax.Array, rng: jax.Array | None = None) -> jax.Array:
        mean = networks.policy_mean(params, obs)
        if deterministic:
            return mean
        return networks.sample(mean, rng)

    return act
