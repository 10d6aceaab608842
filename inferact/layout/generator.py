"""The scene layout generator pi_S(i_j, q_j | I(m), j): a categorical over objects and a Gaussian placement.

Two MLPs (paper: [64, 16] each). The first reads one-hot(motion) ++ one-hot(slot j) and gives the
logits of the object categorical; the second reads the same plus one-hot(chosen object) and gives
the mean of a diagonal Gaussian over a normalised placement u = (u_x, u_y, u_yaw) whose log-std is a
learned, state-independent vector (one shared by every object, or one per object with
``GeneratorConfig.per_object_std``). A placement is realised from u through the motion's
:class:`PlacementFrame` (x = cx + hx u_x, y = cy + hy u_y, yaw = pi u_yaw): an affine map, so the
placement itself is Gaussian and the PPO ratio (a difference of log-probabilities) is the same in
either space. Everything here is pure JAX and jittable; parameters are plain dicts of arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from inferact.layout.config import GeneratorConfig

MAX_COORDINATE = 19.0
"""Realised x, y are clipped to +- this (layout files allow 20 m)."""


@dataclass(frozen=True)
class GeneratorShape:
    """Sizes of the generator's inputs and outputs."""

    num_motions: int
    num_slots: int
    num_objects: int


def _mlp_init(key: jax.Array, sizes: list[int], out_scale: float = 1.0) -> list[dict]:
    layers = []
    keys = jax.random.split(key, len(sizes) - 1)
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
        scale = out_scale if i == len(sizes) - 2 else 1.0
        w = jax.random.normal(k, (n_in, n_out)) * scale * math.sqrt(2.0 / n_in)
        layers.append({"w": w.astype(jnp.float32), "b": jnp.zeros((n_out,), jnp.float32)})
    return layers


def mlp_apply(layers: list[dict], x: jax.Array) -> jax.Array:
    """ReLU MLP with a linear last layer."""
    for i, layer in enumerate(layers):
        x = x @ layer["w"] + layer["b"]
        if i < len(layers) - 1:
            x = jax.nn.relu(x)
    return x


def init_generator(key: jax.Array, shape: GeneratorShape, config: GeneratorConfig) -> dict:
    """Fresh parameters: near-uniform object logits and placement means near the frame centre."""
    k_obj, k_place = jax.random.split(key)
    ctx = shape.num_motions + shape.num_slots
    hidden = [int(h) for h in config.hidden_sizes]
    return {
        "object": _mlp_init(k_obj, [ctx, *hidden, shape.num_objects], out_scale=0.01),
        "placement": _mlp_init(k_place, [ctx + shape.num_objects, *hidden, 3], out_scale=0.01),
        "log_std": jnp.full((shape.num_objects, 3) if config.per_object_std else (3,), config.init_log_std, jnp.float32),
    }


def generator_key(seed: int) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(state rng, generator init key, frame value init key): a stream apart from the controller's."""
    key = jax.random.PRNGKey(seed + 7919)
    key, k_gen, k_fv = jax.random.split(key, 3)
    return key, k_gen, k_fv


def initial_generator(st) -> dict:
    """The generator's parameters before any update (the same for every variant of a seed) for a
    :class:`inferact.layout.dual.LayoutSetup` ``st``."""
    return init_generator(generator_key(st.config.seed)[1], st.shape, st.config.generator)


def _context(motion_ids: jax.Array, shape: GeneratorShape) -> jax.Array:
    """(B, L, M + L) one-hot(motion) ++ one-hot(slot)."""
    B, L = motion_ids.shape[0], shape.num_slots
    m = jax.nn.one_hot(motion_ids, shape.num_motions)
    m = jnp.broadcast_to(m[:, None, :], (B, L, shape.num_motions))
    j = jnp.broadcast_to(jnp.eye(L)[None], (B, L, L))
    return jnp.concatenate([m, j], axis=-1)


def object_logits(params: dict, motion_ids: jax.Array, shape: GeneratorShape) -> jax.Array:
    """(B, L, N) logits of the object categorical for every env's motion and every slot."""
    return mlp_apply(params["object"], _context(motion_ids, shape))


def placement_mean(params: dict, motion_ids: jax.Array, object_ids: jax.Array, shape: GeneratorShape) -> jax.Array:
    """(B, L, 3) mean of the normalised placement u given the chosen objects (B, L)."""
    x = jnp.concatenate([_context(motion_ids, shape), jax.nn.one_hot(jnp.maximum(object_ids, 0), shape.num_objects)], -1)
    return mlp_apply(params["placement"], x)


def log_std(params: dict, config: GeneratorConfig, object_ids: jax.Array | None = None) -> jax.Array:
    """The clamped placement log-std: (3,) when shared; per object (N, 3), or (..., 3) for ``object_ids`` (...)."""
    ls = jnp.maximum(params["log_std"], config.min_log_std)
    if ls.ndim == 2 and object_ids is not None:
        return ls[jnp.maximum(object_ids, 0)]
    return ls


def object_log_std(params: dict, config: GeneratorConfig, num_objects: int) -> np.ndarray:
    """(N, 3) clamped log-std of each object's placement (the shared vector repeated when there is one)."""
    return np.broadcast_to(np.asarray(log_std(params, config)), (num_objects, 3))


def gaussian_log_prob(u: jax.Array, mean: jax.Array, logstd: jax.Array) -> jax.Array:
    """Sum over the last axis of the diagonal normal log-density."""
    z = (u - mean) * jnp.exp(-logstd)
    return jnp.sum(-0.5 * z * z - logstd - 0.5 * math.log(2 * math.pi), axis=-1)


def log_prob(params: dict, motion_ids, object_ids, u, shape: GeneratorShape, config: GeneratorConfig) -> jax.Array:
    """(B, L) log pi_S(i_j, u_j | m, j) = log softmax(logits)[i_j] + log N(u_j; mu(m, j, i_j), sigma)."""
    logp_obj = jax.nn.log_softmax(object_logits(params, motion_ids, shape), axis=-1)
    lp_i = jnp.take_along_axis(logp_obj, jnp.maximum(object_ids, 0)[..., None], axis=-1)[..., 0]
    lp_q = gaussian_log_prob(u, placement_mean(params, motion_ids, object_ids, shape), log_std(params, config, object_ids))
    return lp_i + lp_q


def categorical_entropy(params: dict, motion_ids, shape: GeneratorShape) -> jax.Array:
    """(B, L) entropy of the object categorical."""
    logp = jax.nn.log_softmax(object_logits(params, motion_ids, shape), axis=-1)
    return -jnp.sum(jnp.exp(logp) * logp, axis=-1)


def sample(params: dict, key: jax.Array, motion_ids, shape: GeneratorShape, config: GeneratorConfig):
    """One layout sample per env: (object ids (B, L) int32, u (B, L, 3), log-prob (B, L))."""
    k_obj, k_u = jax.random.split(key)
    logits = object_logits(params, motion_ids, shape)
    ids = jax.random.categorical(k_obj, logits, axis=-1).astype(jnp.int32)
    mean = placement_mean(params, motion_ids, ids, shape)
    u = mean + jnp.exp(log_std(params, config, ids)) * jax.random.normal(k_u, mean.shape)
    return ids, u, log_prob(params, motion_ids, ids, u, shape, config)


# ---- the PPO (contextual bandit) update ----------------------------------------------------------------

def optimizer(config: GeneratorConfig) -> optax.GradientTransformation:
    """Adam with a global-norm clip: the generator's optimiser."""
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.learning_rate))


def entropy_coef_at(config: GeneratorConfig, env_steps) -> jax.Array:
    """The entropy bonus at ``env_steps``: ``entropy_coef_start`` moved linearly to ``entropy_coef`` over
    ``entropy_anneal_steps``, then ``entropy_coef`` (``entropy_coef`` throughout without a start value)."""
    if config.entropy_coef_start is None or config.entropy_anneal_steps <= 0:
        return jnp.asarray(config.entropy_coef, jnp.float32)
    frac = jnp.clip(jnp.asarray(env_steps, jnp.float32) / config.entropy_anneal_steps, 0.0, 1.0)
    return jnp.asarray(config.entropy_coef_start + frac * (config.entropy_coef - config.entropy_coef_start), jnp.float32)


def surrogate_loss(params: dict, batch: dict, shape: GeneratorShape, config: GeneratorConfig):
    """PPO's clipped surrogate of one window's samples minus the entropy bonus on the object categorical.

    ``batch``: motion (B,), ids (B, L) (-1: empty slot), u (B, L, 3), mask (B, L), old_logp (B,), adv (B,), and
    optionally entropy_coef (a scalar, default ``config.entropy_coef``). Returns (loss, stats)."""
    lp = log_prob(params, batch["motion"], jnp.maximum(batch["ids"], 0), batch["u"], shape, config)
    lp = jnp.sum(lp * batch["mask"], axis=-1)
    ratio = jnp.exp(lp - batch["old_logp"])
    adv, eps = batch["adv"], config.clip_epsilon
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - eps, 1 + eps) * adv)
    ent = jnp.sum(categorical_entropy(params, batch["motion"], shape) * batch["mask"]) / jnp.maximum(jnp.sum(batch["mask"]), 1.0)
    coef = batch.get("entropy_coef", config.entropy_coef)
    return -jnp.mean(surrogate) - coef * ent, {"generator/entropy": ent, "generator/ratio": jnp.mean(ratio),
                                                "generator/entropy_coef": jnp.asarray(coef, jnp.float32)}


def update(params: dict, opt_state, batch: dict, shape: GeneratorShape, config: GeneratorConfig,
           opt: optax.GradientTransformation):
    """``config.epochs`` gradient steps of :func:`surrogate_loss` on one window's batch; (params, opt_state, stats
    of the last step)."""
    grad = jax.grad(surrogate_loss, has_aux=True)

    def epoch(carry, _):
        params, opt_state = carry
        g, stats = grad(params, batch, shape, config)
        updates, opt_state = opt.update(g, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), stats

    (params, opt_state), stats = jax.lax.scan(epoch, (params, opt_state), None, length=config.epochs)
    return params, opt_state, {k: v[-1] for k, v in stats.items()}


# ---- placement frame -----------------------------------------------------------------------------

@dataclass(frozen=True)
class PlacementFrame:
    """Per motion: where u = 0 lands and what |u| = 1 spans, (M, 2) each, metres."""

    centre: np.ndarray
    half_extent: np.ndarray


def placement_frame(root_xy: list[np.ndarray], config: GeneratorConfig) -> PlacementFrame:
    """The bounding box of each motion's root positions (every frame), grown by ``placement_margin``: the
    region the motion covers, and nothing else (no contact label, no ground truth)."""
    centres, halves = [], []
    for xy in root_xy:
        lo, hi = np.min(xy, axis=0), np.max(xy, axis=0)
        centres.append((lo + hi) / 2)
        halves.append(np.maximum((hi - lo) / 2, config.min_half_extent) + config.placement_margin)
    return PlacementFrame(np.asarray(centres, np.float32), np.asarray(halves, np.float32))


def wrap_angle(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def realise(u: jax.Array, motion_ids: jax.Array, centre: jax.Array, half_extent: jax.Array) -> jax.Array:
    """(B, L, 3) placements (x, y, yaw) from normalised u; works with numpy or jax arrays."""
    c = jnp.asarray(centre)[motion_ids][:, None, :]
    h = jnp.asarray(half_extent)[motion_ids][:, None, :]
    xy = jnp.clip(c + h * u[..., :2], -MAX_COORDINATE, MAX_COORDINATE)
    return jnp.concatenate([xy, wrap_angle(jnp.pi * u[..., 2:3])], axis=-1)
