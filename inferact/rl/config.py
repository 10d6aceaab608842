"""Configuration of the controller networks and the PPO trainer, with presets.

The ``paper`` preset follows the INFERACT paper's Implementation Details
(policy/critic MLP [512, 256, 64], fixed diagonal Gaussian, 128-D object
embedding and placement projection per slot) and, where the paper is silent,
the ASE/AMP humanoid PPO settings it builds on (Peng et al. 2021/2022,
``amp_humanoid.yaml``: horizon 32, gamma 0.99, GAE lambda 0.95, clip 0.2,
grad-norm 1.0, action_std exp(-2.9), bounds loss 10, input normalisation,
advantage normalisation), scaled to MJX batch sizes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from inferact.errors import InferactError, require

ACTIVATIONS = ("relu", "elu", "tanh", "silu")


@dataclass(frozen=True)
class NetworkConfig:
    """Shape of the policy and critic and of the observation they read.

    The observation is ``concat(s^H (proprio_dim), s^R (ref_dim), slots)`` with
    ``num_slots`` slots of ``[object_index, x, y, yaw]`` (index -1 = empty).
    """

    proprio_dim: int = 125
    """Length of the proprioception block s^H at the start of the observation."""
    ref_dim: int = 127
    """Length of the reference-motion block s^R that follows s^H."""
    num_slots: int = 1
    """Number of object slots at the end of the observation (0: no scene encoder)."""
    num_objects: int = 1
    """Catalogue size; the embedding has one more row, used for empty slots (index -1)."""
    embed_dim: int = 128
    """Width of the per-slot object embedding and of the placement projection (paper: 128)."""
    hidden_sizes: tuple[int, ...] = (512, 256, 64)
    """Hidden layer widths of both the policy and the critic MLP (paper: [512, 256, 64])."""
    activation: str = "relu"
    """Hidden activation: one of relu, elu, tanh, silu."""
    action_std: float = math.exp(-2.9)
    """Fixed standard deviation of every action dimension (ASE/AMP action_std exp(-2.9))."""
    policy_output_scale: float = 0.01
    """Init scale of the policy's last layer, so the initial mean action is near its bias."""
    action_bias_init: tuple[float, ...] = ()
    """Initial bias of the policy's output (one value per action; empty = zeros). The tracker
    sets it to the reference clips' mean pose, so an untrained policy holds a human pose instead
    of the joints' mid-range (which folds the character up); it is trained like any bias."""

    @property
    def flat_dim(self) -> int:
        """Length of the normalised, non-scene part of the observation."""
        return self.proprio_dim + self.ref_dim

    @property
    def observation_size(self) -> int:
        """Total observation length this network reads."""
        return self.flat_dim + 4 * self.num_slots

    def validate(self) -> None:
        """Raise :class:`InferactError` for a shape that cannot work."""
        require(self.proprio_dim >= 0 and self.ref_dim >= 0 and self.flat_dim > 0,
                f"network proprio_dim={self.proprio_dim}, ref_dim={self.ref_dim}: need non-negative sizes with a positive sum")
        require(self.num_slots >= 0, f"network num_slots={self.num_slots} must be >= 0")
        require(self.num_slots == 0 or self.num_objects >= 1,
                f"network num_objects={self.num_objects} must be >= 1 when there are object slots")
        require(self.embed_dim >= 1, f"network embed_dim={self.embed_dim} must be >= 1")
        require(len(self.hidden_sizes) >= 1 and all(int(h) >= 1 for h in self.hidden_sizes),
                f"network hidden_sizes={self.hidden_sizes} must be a non-empty list of positive widths")
        require(self.activation in ACTIVATIONS,
                f"network activation {self.activation!r} is unknown; use one of {', '.join(ACTIVATIONS)}")
        require(all(math.isfinite(b) and abs(b) <= 1.0 for b in self.action_bias_init),
                "network action_bias_init values must be finite and within [-1, 1]")
        require(self.action_std > 0 and math.isfinite(self.action_std),
                f"network action_std={self.action_std} must be a positive finite number")


@dataclass(frozen=True)
class PPOConfig:
    """Everything the PPO loop needs; one training iteration = one rollout of
    ``num_envs x unroll_length`` steps followed by ``update_epochs x num_minibatches``
    gradient steps."""

    num_envs: int = 4096
    """Parallel environments; the leading (shardable) batch axis of every rollout array."""
    unroll_length: int = 32
    """Env steps per environment per iteration (ASE horizon_length 32)."""
    num_minibatches: int = 4
    """Minibatches per epoch; num_envs * unroll_length must be divisible by it."""
    update_epochs: int = 5
    """Passes over each rollout batch."""
    learning_rate: float = 5e-5
    """Adam step size (ASE uses 2e-5 at minibatch 16384; larger MJX batches take a bit more)."""
    learning_rate_end: float | None = None
    """Step size reached after ``learning_rate_decay_timesteps`` env steps, linearly, and kept
    after (None: constant ``learning_rate``). Counted in env steps, so a resumed run follows the same
    schedule and a run stopped by ``--minutes`` ends where its env steps put it."""
    learning_rate_decay_timesteps: int | None = None
    """Env steps over which the step size falls to ``learning_rate_end`` (None: ``num_timesteps``)."""
    discount: float = 0.99
    """Reward discount gamma."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_epsilon: float = 0.2
    """PPO ratio clip."""
    value_loss_coef: float = 0.5
    """Scale of the value loss; the critic's gradient is clipped separately from the policy's."""
    bounds_loss_coef: float = 10.0
    """Weight of ASE's penalty on mean actions outside [-bound, bound] (a fixed-variance
    Gaussian has no entropy term, so nothing else keeps the mean in range)."""
    action_bound: float = 1.0
    """Soft bound on the policy mean used by the bounds loss."""
    max_grad_norm: float = 1.0
    """Global-norm clip applied to the policy's and the critic's gradients separately."""
    reward_scaling: float = 1.0
    """Multiplier on rewards before GAE (logged rewards are unscaled)."""
    normalize_advantages: bool = True
    """Standardise advantages per minibatch."""
    normalize_observations: bool = True
    """Keep running mean/std of observations (object indices are never normalised)."""
    obs_clip: float = 5.0
    """Clip normalised observations to +-obs_clip."""
    seed: int = 0
    """Seed of all randomness: network init, env resets, action noise, minibatch shuffles."""
    num_timesteps: int = 200_000_000
    """Total env steps to train for, rounded up to whole iterations."""
    max_train_seconds: float | None = None
    """Stop after this much wall time in this process (None: no limit); checkpoints at the stop."""
    log_interval: int = 10
    """Iterations between progress_fn calls (the last iteration always logs)."""
    checkpoint_interval: int = 100
    """Iterations between checkpoints when a checkpoint directory is given (the last always saves)."""
    keep_checkpoints: int = 3
    """How many of the latest checkpoints to keep."""
    checkpoint_env_state: bool = True
    """Save the envs' physics state too, so a resumed run continues bit-for-bit; without it
    a resume starts from freshly reset envs."""
    devices: int | None = None
    """Local devices to split the envs over, data-parallel (None: every visible device);
    num_envs must be a multiple of it. Results keep their structure for any count."""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    """Policy/critic shape."""

    @property
    def batch_size(self) -> int:
        """Env samples collected per iteration."""
        return self.num_envs * self.unroll_length

    @property
    def minibatch_size(self) -> int:
        """Samples per gradient step."""
        return self.batch_size // self.num_minibatches

    @property
    def num_iterations(self) -> int:
        """Training iterations implied by num_timesteps."""
        return max(1, math.ceil(self.num_timesteps / self.batch_size))

    def validate(self) -> None:
        """Raise :class:`InferactError` for values that cannot train."""
        for name in ("num_envs", "unroll_length", "num_minibatches", "update_epochs",
                     "num_timesteps", "log_interval", "checkpoint_interval", "keep_checkpoints"):
            require(int(getattr(self, name)) >= 1, f"ppo {name}={getattr(self, name)} must be a positive integer")
        require(self.batch_size % self.num_minibatches == 0,
                f"ppo num_envs*unroll_length={self.batch_size} is not divisible by num_minibatches={self.num_minibatches}; change one of them")
        require(self.learning_rate > 0, f"ppo learning_rate={self.learning_rate} must be > 0")
        require(self.learning_rate_end is None or self.learning_rate_end > 0,
                f"ppo learning_rate_end={self.learning_rate_end} must be > 0 or None (constant step size)")
        require(self.learning_rate_decay_timesteps is None or int(self.learning_rate_decay_timesteps) >= 1,
                f"ppo learning_rate_decay_timesteps={self.learning_rate_decay_timesteps} must be a positive integer or None (num_timesteps)")
        require(0.0 <= self.discount <= 1.0, f"ppo discount={self.discount} must be in [0, 1]")
        require(0.0 <= self.gae_lambda <= 1.0, f"ppo gae_lambda={self.gae_lambda} must be in [0, 1]")
        require(self.clip_epsilon > 0, f"ppo clip_epsilon={self.clip_epsilon} must be > 0")
        require(self.max_grad_norm > 0, f"ppo max_grad_norm={self.max_grad_norm} must be > 0")
        require(self.obs_clip > 0, f"ppo obs_clip={self.obs_clip} must be > 0")
        require(self.max_train_seconds is None or self.max_train_seconds > 0,
                f"ppo max_train_seconds={self.max_train_seconds} must be positive or None")
        require(self.devices is None or int(self.devices) >= 1,
                f"ppo devices={self.devices} must be a positive integer or None (all visible devices)")
        self.network.validate()

    def to_dict(self) -> dict:
        """JSON-ready nested dict (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "PPOConfig":
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        values = dict(values)
        net = dict(values.pop("network", {}))
        _check_keys(NetworkConfig, net, "network")
        _check_keys(cls, values, "ppo")
        if "hidden_sizes" in net:
            net["hidden_sizes"] = tuple(int(h) for h in net["hidden_sizes"])
        if "action_bias_init" in net:
            net["action_bias_init"] = tuple(float(b) for b in net["action_bias_init"])
        return cls(network=NetworkConfig(**net), **values)

    def replace(self, **changes) -> "PPOConfig":
        """Copy with some fields changed (``network`` may be a dict of network fields)."""
        net = changes.pop("network", None)
        if isinstance(net, dict):
            net = dataclasses.replace(self.network, **net)
        if net is not None:
            changes["network"] = net
        _check_keys(PPOConfig, changes, "ppo")
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class WarmStartConfig:
    """The supervised fit of the policy mean to the reference-PD controller before PPO (fresh runs
    only; see :mod:`inferact.rl.warm_start` for why)."""

    enabled: bool = True
    """Fit before the first PPO iteration (False: start from the network's initialisation)."""
    num_envs: int = 256
    """Envs stepping the reference-PD controller to collect states."""
    steps: int = 32
    """Control steps per env (envs that end reset with reference-state init, as in training)."""
    sgd_steps: int = 400
    """Adam steps of the regression."""
    minibatch_size: int = 1024
    """Samples per regression step."""
    learning_rate: float = 1e-3
    """Adam step size of the regression."""

    def validate(self) -> None:
        """Raise :class:`InferactError` for values that cannot run."""
        for name in ("num_envs", "steps", "sgd_steps", "minibatch_size"):
            require(int(getattr(self, name)) >= 1, f"warm_start {name}={getattr(self, name)} must be a positive integer")
        require(self.learning_rate > 0, f"warm_start learning_rate={self.learning_rate} must be > 0")

    @classmethod
    def from_dict(cls, values: dict | None) -> "WarmStartConfig":
        """Inverse of ``dataclasses.asdict``; None (a run folder written before the warm start existed,
        so trained without it) gives a disabled one."""
        if values is None:
            return cls(enabled=False)
        _check_keys(cls, values, "warm_start")
        return cls(**values)


SMOKE_WARM_START = {"num_envs": 8, "steps": 8, "sgd_steps": 50, "minibatch_size": 64}
"""The warm start's sizes in the smoke preset of both the tracker and the dual loop (seconds on a CPU)."""


def _check_keys(cls, values: dict, what: str) -> None:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InferactError(f"unknown {what} config field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")


def smoke_config(**changes) -> PPOConfig:
    """A few seconds on a 2-core CPU: tiny batch and tiny networks."""
    base = PPOConfig(
        num_envs=32, unroll_length=16, num_minibatches=4, update_epochs=4,
        learning_rate=1e-3, bounds_loss_coef=1.0, num_timesteps=32 * 16 * 10,
        log_interval=2, checkpoint_interval=5, keep_checkpoints=2,
        network=NetworkConfig(hidden_sizes=(64, 64), embed_dim=16),
    )
    return base.replace(**changes)


def paper_config(**changes) -> PPOConfig:
    """GPU scale (one H100): 8192 envs x 32 steps = 262k samples per iteration,
    4 minibatches of 65k, 5 epochs; about 20 minutes at 150k samples/s is 180M steps."""
    base = PPOConfig(
        num_envs=8192, unroll_length=32, num_minibatches=4, update_epochs=5,
        learning_rate=5e-5, num_timesteps=180_000_000, log_interval=5, checkpoint_interval=50,
        network=NetworkConfig(),
    )
    return base.replace(**changes)


def cpu_config(**changes) -> PPOConfig:
    """Real learning on a few CPU cores over the native MuJoCo backend: the paper's networks, 256 envs
    x 32 steps = 8192 samples per iteration, 4 minibatches of 2048, 2 epochs; a larger step size than
    the GPU preset's for the 32x smaller batch. Two epochs, not five: on 2 cores the update of the
    paper's networks is compute-bound, so training runs at about 3k samples/s with 5 epochs and 5-6k
    with 2 (results/README.md); on proc:sit:0.45 without the warm start both reached the same score at
    12 minutes (0.34-0.35), the 2-epoch run on 1.6x the samples."""
    base = PPOConfig(
        num_envs=256, unroll_length=32, num_minibatches=4, update_epochs=2,
        learning_rate=2e-4, num_timesteps=50_000_000, log_interval=2, checkpoint_interval=10,
        learning_rate_end=CPU_LEARNING_RATE_END, learning_rate_decay_timesteps=CPU_DECAY_TIMESTEPS,
        network=NetworkConfig(),
    )
    return base.replace(**changes)


CPU_LEARNING_RATE_END = 2e-5
CPU_DECAY_TIMESTEPS = 18_000_000
"""The cpu preset's step size falls linearly from 2e-4 to 2e-5 over 18M env steps (about an hour of a tracker
run on 2 cores), then stays: what took walk from missing to meeting its target (results/tracker walk_lrd) and
armchair to 0.671 / 0.94 (armchair_hybrid); every physics method of the cpu suites trains with it."""
CPU_ENV = {"first_frame_start_prob": 0.25, "max_penetration": 0.02}
"""Env settings of the cpu preset for every controller (tracker, layout runs, SUMMON in physics): a quarter of
training episodes start at frame 0 (ASE's hybrid initialisation), the rest at random frames (the paper's RSI); an
episode ends when a body is held more than 2 cm inside an object after its first two steps, since MuJoCo's soft
contacts otherwise keep a random-frame start that overlaps an object inside it (protocol row 20: on chair_mo this
took Ours from 0.031 to 0.392 at equal env steps)."""


PRESETS = {"smoke": smoke_config, "cpu": cpu_config, "paper": paper_config}


def preset(name: str, **changes) -> PPOConfig:
    """The named preset (``smoke``, ``cpu`` or ``paper``) with optional field overrides."""
    if name not in PRESETS:
        raise InferactError(f"unknown PPO preset {name!r}; use one of {', '.join(PRESETS)}")
    return PRESETS[name](**changes)
