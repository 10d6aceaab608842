"""Tracking score and success rate of a controller (the paper's two physics metrics).

Per clip, ``num_rollouts`` deterministic rollouts (the policy's mean action) start at
the clip's first frame, each from a slightly perturbed initial state, and run over the
clip's whole length. Tracking score = mean over the clip's steps of r_t (Eq. 1), with
r_t = 0 for every step after an early termination; success = the episode reaches the
clip's end and the largest position error of hands, feet, head and pelvis stays below
``success_distance`` throughout. See ``paper/protocol.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import jax
import jax.numpy as jnp
import numpy as np

from inferact.rl.networks import ModelParams, PPONetworks


@dataclass(frozen=True)
class EvalConfig:
    """How a controller is evaluated."""

    num_rollouts: int = 16
    """Rollouts per clip (each from its own perturbed initial state)."""
    init_pos_noise: float = 0.02
    """Uniform +- perturbation of the initial root position (metres)."""
    init_joint_noise: float = 0.05
    """Uniform +- perturbation of the initial hinge angles (radians)."""
    success_distance: float = 0.3
    """A rollout fails once any of hands, feet, head, pelvis is farther than this from the reference (metres)."""
    seed: int = 12345
    """Seed of the perturbations."""


@dataclass
class ClipResult:
    """Evaluation of one clip."""

    motion: str
    tracking_score: float
    success_rate: float
    scores: list[float] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    max_errors: list[float] = field(default_factory=list)
    steps: int = 0
    contact_rate: float = 0.0
    """Fraction of steps (while alive) with character-object contact."""
    nan_resets: int = 0


@dataclass
class EvalReport:
    """Per-clip results and their average."""

    clips: list[ClipResult]

    @property
    def tracking_score(self) -> float:
        return float(np.mean([c.tracking_score for c in self.clips]))

    @property
    def success_rate(self) -> float:
        return float(np.mean([c.success_rate for c in self.clips]))

    def to_dict(self) -> dict:
        return {
            "tracking_score": self.tracking_score,
            "success_rate": self.success_rate,
            "clips": [asdict(c) for c in self.clips],
        }


def eval_env_config(env_config, config: EvalConfig):
    """The training env's settings for evaluation: start at frame 0, perturbed, no time limit, the
    termination bounds at 1x (a training-only widening, ``termination_scale_start``, is dropped)."""
    return replace(
        env_config,
        reference_state_init=False,
        termination_scale_start=1.0,
        init_pos_noise=config.init_pos_noise,
        init_joint_noise=config.init_joint_noise,
        episode_length=10**9,
    )


def make_rollout_fn(env, networks: PPONetworks, num_steps: int, with_layout: bool = False):
    """Jitted (params, motion_id, keys[, ids, placements]) -> per-rollout (score_sum, alive_steps, max_error, fell,
    contact_steps, nan). With ``with_layout`` every rollout starts with the given layout (ids (L,), placements
    (L, 3)) instead of the env's own, so one compiled program evaluates any layout."""

    def one(params: ModelParams, motion_id, key, ids=None, placements=None):
        state = env.reset_to(key, motion_id, 0.0, ids, placements)

        def body(carry, _):
            state, alive, total, steps, max_err, contact, nan = carry
            action = networks.policy_mean(params, state.obs)
            nxt = env.step(state, action)
            m = nxt.metrics
            total = total + alive * m["reward"]
            steps = steps + alive
            max_err = jnp.where(alive > 0, jnp.maximum(max_err, m["max_body_error"]), max_err)
            contact = contact + alive * m["contact"]
            nan = nan + alive * m["nan_resets"]
            ended_early = m["terminated"] * alive
            alive = alive * (1.0 - nxt.done)
            return (nxt, alive, total, steps, max_err, contact, nan), ended_early

        init = (state, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        (_, _, total, steps, max_err, contact, nan), early = jax.lax.scan(body, init, None, length=num_steps)
        return total, steps, max_err, early.sum() > 0, contact, nan

    if with_layout:
        return jax.jit(jax.vmap(one, in_axes=(None, None, 0, None, None)))
    return jax.jit(jax.vmap(lambda p, m, k: one(p, m, k), in_axes=(None, None, 0)))


def clip_steps(env) -> list[int]:
    """Control steps of each clip of ``env`` (an episode runs over the clip's whole length)."""
    from inferact.sim.config import clip_control_steps

    return [clip_control_steps(float(d), env.dt) for d in np.asarray(env.library.duration)]


def clip_result(name: str, n: int, outputs, config: EvalConfig) -> ClipResult:
    """One clip's :class:`ClipResult` from a rollout function's outputs over ``n`` scored steps."""
    total, steps, max_err, early, contact, nan = jax.device_get(outputs)
    scores = (total / n).tolist()  # steps after a fall count as 0
    success = [(not e) and (m < config.success_distance) for e, m in zip(early, max_err)]
    return ClipResult(
        motion=name,
        tracking_score=float(np.mean(scores)),
        success_rate=float(np.mean(success)),
        scores=[float(s) for s in scores],
        successes=[bool(s) for s in success],
        max_errors=[float(m) for m in max_err],
        steps=n,
        contact_rate=float(np.sum(contact) / max(np.sum(steps), 1.0)),
        nan_resets=int(np.sum(nan)),
    )


_ROLLOUT_FNS: dict = {}


def _cached_rollout_fn(env, networks: PPONetworks, num_steps: int):
    """:func:`make_rollout_fn`, compiled once per (env, networks, length): a run evaluates every few
    iterations, and a program holding host callbacks (native physics) is not in JAX's disk cache."""
    key = (id(env), id(networks), num_steps)
    hit = _ROLLOUT_FNS.get(key)
    if hit is None or hit[0] is not env or hit[1] is not networks:
        if len(_ROLLOUT_FNS) > 8:
            _ROLLOUT_FNS.clear()
        hit = _ROLLOUT_FNS[key] = (env, networks, make_rollout_fn(env, networks, num_steps))
    return hit[2]


def evaluate(env, networks: PPONetworks, params: ModelParams, names: list[str], config: EvalConfig = EvalConfig()) -> EvalReport:
    """Evaluate ``params`` on every clip of ``env`` (an env built with :func:`eval_env_config`)."""
    steps = clip_steps(env)
    rollout = _cached_rollout_fn(env, networks, max(steps))  # one program for every clip
    keys = jax.random.split(jax.random.PRNGKey(config.seed), config.num_rollouts)
    return EvalReport([clip_result(name, steps[i], rollout(params, jnp.int32(i), keys), config) for i, name in enumerate(names)])


class LayoutEvaluator:
    """:func:`evaluate` with the layout as an argument: compiled once, then called for any layouts (the
    ablation curves' points during training and the final summary use the same program and protocol)."""

    def __init__(self, env, networks: PPONetworks, names: list[str], config: EvalConfig = EvalConfig()):
        self.env, self.names, self.config = env, list(names), config
        self.steps = clip_steps(env)
        self.rollout = make_rollout_fn(env, networks, max(self.steps), with_layout=True)
        self.keys = jax.random.split(jax.random.PRNGKey(config.seed), config.num_rollouts)

    def __call__(self, params: ModelParams, layout_ids, layout_q) -> EvalReport:
        """``layout_ids`` (M, L) int and ``layout_q`` (M, L, 3): clip i is evaluated with layout i."""
        ids, q = np.asarray(layout_ids, np.int32), np.asarray(layout_q, np.float32)
        return EvalReport([clip_result(name, self.steps[i], self.rollout(params, jnp.int32(i), self.keys, jnp.asarray(ids[i]),
                                                                          jnp.asarray(q[i])), self.config)
                           for i, name in enumerate(self.names)])
