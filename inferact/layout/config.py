"""Configuration of a layout-generation run (generator, frame value network, pose priors, loop).

The sizes follow the paper's Implementation Details where it gives them (generator MLPs
[64, 16], frame value MLP [256, 128, 64], layouts resampled every 512 steps, frame value
network updated every 32 controller updates); everything else is our choice, stated here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from inferact.errors import InferactError, require
from inferact.eval.tracking import EvalConfig
from inferact.rl.config import CPU_ENV, SMOKE_WARM_START, PPOConfig, WarmStartConfig, preset as ppo_preset
from inferact.sim.config import EnvConfig
from inferact.sim.slots import MAX_SLOTS


WINDOW_STARTS = ("uniform", "episode")
"""LayoutConfig.window_starts: a window's reset at a uniform frame, or at the env's own episode-start draw."""


@dataclass(frozen=True)
class GeneratorConfig:
    """The scene layout generator pi_S and its PPO (contextual bandit) update."""

    hidden_sizes: tuple[int, ...] = (64, 16)
    """Hidden widths of both MLPs: the object categorical and the placement Gaussian (paper: [64, 16])."""
    init_log_std: float = 0.0
    """Initial log-std of the placement Gaussian in normalised units: 0 = one half-extent, so the initial
    distribution spreads over the whole region the motion covers (+- 1 sigma spans the box plus margin) and
    yaw has std pi (near-uniform). Every variant starts from it; nothing about contacts or the object enters."""
    per_object_std: bool = False
    """False: one learned log-std vector for every object's placement Gaussian (x, y, yaw). True: one per object, so
    a chair's yaw can narrow on its own draws while yaw-indifferent objects (tables, stools, crates: most of the
    catalogue) leave theirs wide; with a shared one the yaw std was still 2.6 rad after 4M env steps on armchair and
    every chair was scored at random headings (paper/protocol.md row 21)."""
    min_log_std: float = -4.0
    """Lower clamp of the learned log-std, so the Gaussian never collapses to a point."""
    placement_margin: float = 0.5
    """Metres added to each half-extent of the bounding box of all the clip's root (pelvis) positions, every
    frame of the whole clip. Placement means are parameterised as centre + half_extent * u (u = 0 is the box
    centre; |u| ~ 1 is its edge plus this margin) and yaw = pi * u_yaw; the initial mean is u ~ 0 (the
    placement head's last layer starts at 1 % scale), the same for every variant."""
    min_half_extent: float = 0.3
    """Lower bound (metres) on the box half-extent, so a motion that barely moves still gets room to search."""
    learning_rate: float = 3e-3
    """Adam step size of the generator."""
    epochs: int = 8
    """Gradient steps on each window's batch (one sample per env)."""
    clip_epsilon: float = 0.2
    """PPO ratio clip of the generator's surrogate."""
    entropy_coef: float = 0.01
    """Bonus on the categorical's entropy, so the object choice does not collapse before the controller can tell objects apart."""
    entropy_coef_start: float | None = None
    """Entropy bonus at env step 0, moved linearly to ``entropy_coef`` over ``entropy_anneal_steps`` env steps and
    held there: a broad object choice while every object's placement and the controller are still being learned,
    then the commitment ``entropy_coef`` allows. None: ``entropy_coef`` from the start."""
    entropy_anneal_steps: int = 0
    """Env steps of the anneal from ``entropy_coef_start`` to ``entropy_coef`` (0: none)."""
    normalize_advantages: bool = True
    """Divide each window's advantages by their std (PPO's usual unit-std advantages). False: advantages in the
    return's own units, so the categorical's preference follows how much better an object is rather than only
    whether it is better: with the entropy bonus its fixed point is p_i ~ exp(dR_i / entropy_coef), dR_i the
    object's mean return over the others' (paper/protocol.md row 18: measured on armchair, not adopted)."""
    baseline_rate: float = 0.1
    """Advantage = return - b, with b a running mean per motion (and start-time bin) updated b += rate * (mean return - b)."""
    baseline_bins: int = 1
    """Start-time bins of the baseline: a window's b is the running mean of the windows of its motion whose first
    episode started in the same 1/K of the clip (1: one baseline per motion). The start time is drawn independently
    of the layout, so this is a variance reduction, not a change of the objective."""
    max_grad_norm: float = 1.0
    """Global-norm gradient clip."""


@dataclass(frozen=True)
class FrameValueConfig:
    """The frame value network V_phi(p_t, c_t) of Eq. (3)."""

    hidden_sizes: tuple[int, ...] = (256, 128, 64)
    """Hidden widths (paper: [256, 128, 64])."""
    learning_rate: float = 1e-3
    """Adam step size."""
    steps: int = 200
    """Full-batch Adam steps per training round (every ``frame_value_interval`` controller updates)."""
    decay: float = 0.5
    """Collected targets are kept as per-(frame, c) sums; each round multiplies the old sums by this,
    so V_phi follows the improving critic instead of its early estimates."""


@dataclass(frozen=True)
class PriorConfig:
    """Pose priors from clustered contact pelvis poses (Eq. 5)."""

    alpha: float = 2.0
    """Penalty weight: R = R_track - alpha * ||q - q_bar||^2 (the paper's '+ alpha' with alpha < 0). R_track is
    normalised to [0, 1] (see contact_gate), so alpha = 2 makes a 0.3 m miss cost 0.18, a large share of
    a good return but smaller than what a working seat gains over no seat."""
    yaw_scale: float = 0.3
    """Metres per radian of heading error in the distance (and in the clustering features)."""
    seat_depth: float | None = None
    """Where on a seat (any object but a bed) the pelvis prior is compared: None, its support centre (the middle
    of the seat surface); a depth in metres, the middle of the seat's front (+y) ``seat_depth`` metres
    (``inferact.scene.seats.rest_point``), so a deep sofa or table is not placed with the pelvis far back on it."""
    rest_by_pose: bool = False
    """Which point of an object a cluster's pelvis is compared with follows the cluster's pose: a sitting (upright)
    cluster, every object's sitter rest point (``seat_depth``'s, beds included: a bed is sat on from its edge); a
    lying one, the support centre of every object. False: beds' support centre and the other objects' rest point,
    whatever the pose. On the armchair Ours cell of code 2611d21 the generator put ``daybed`` (a bed) where the clip's
    seated pelvis rests 0.36 m behind its front edge (0.13 m on SUMMON's chair; ``scripts/seat_overhang.py``), and no
    evaluation succeeded (paper/protocol.md row 19)."""
    height_scale: float = 0.0
    """Metres of distance per metre between an object's support height and the height its cluster's frames
    need (``pose_prior.support_heights``: the lowest point of pelvis and thighs within ``pose_prior.SEAT_FOOTPRINT``
    of the pelvis), added to the prior's distance. 0: the paper's prior, pose only (x, y, heading). The prior then also
    tells seats of different heights apart: the chair_mo Ours cell of code f6134c3 sat on ``rock`` (0.42 m) with
    the pelvis 7 cm below the reference, and every perturbed rollout ended where the rise starts
    (paper/protocol.md row 22)."""
    distance_threshold: float = 0.6
    """Agglomerative clustering (average linkage) merges clusters closer than this (metres)."""
    min_cluster_fraction: float = 0.1
    """Clusters with fewer than this fraction of the contact frames are dropped as noise."""
    min_contact_frames: int = 5
    """A motion with fewer contact-labelled frames than this gets no prior (and keeps all slots)."""
    max_cluster_frames: int = 2000
    """Evenly subsample more contact frames than this before clustering (quadratic cost)."""


@dataclass(frozen=True)
class LayoutConfig:
    """One layout-generation run: which clips, objects, variant, and every setting of the loop."""

    motions: tuple[str, ...] = ("proc:sit:0.45",)
    """Motion files (.npy ASE / .npz project) or procedural specs ``proc:KIND:HEIGHT[:SEED]``."""
    objects: str = "builtin"
    """Object set: 'builtin' (the 32-object catalogue) or a folder of object JSON files."""
    variant: str = "full"
    """Ablation variant, one of ablations.variants.VARIANTS."""
    crop: str = "auto"
    """'auto': crop real clips to their interaction window; 'none': whole clips (the Table 1 suites)."""
    fps: float = 30.0
    """Control rate the motions are resampled to."""
    curve_points: int = 10
    """Deterministic evaluations of the current most probable layout during training (the ablation curves'
    points), at every ``num_iterations // curve_points`` iterations; 0: none (only the final summary)."""
    curve_interval: int = 0
    """Iterations between curve points, overriding ``curve_points`` when > 0: a run stopped by a time budget
    (``--minutes``) long before ``num_iterations`` still gets its points (e.g. 30 CPU minutes / 10)."""
    preset: str = "smoke"
    """smoke (2-core CPU, minutes) or paper (GPU scale)."""
    seed: int = 0
    """Seed of the controller, the generator and the run folder name."""
    hold_steps: int = 512
    """Control steps each sampled layout is held before it is scored and resampled (paper: 512). A window's start
    resets every env, so no training episode is longer than this: below a clip's length, no episode from frame 0
    (the start evaluation uses) ever reaches the clip's end."""
    window_starts: str = "uniform"
    """Where a window's reset starts each env's episode: 'uniform', a uniform frame of its clip (frame 0 without
    reference state init); 'episode', the env's own episode-start draw, so ``env.first_frame_start_prob`` (and
    ``env.focus_start_prob``) hold for window starts as for the episodes that start after a termination."""
    frame_value_interval: int = 32
    """Controller updates between frame value trainings (and pseudo label / prior refreshes) (paper: 32)."""
    env: EnvConfig = field(default_factory=lambda: EnvConfig(num_slots=MAX_SLOTS))
    """Tracking environment settings. ``num_slots`` is the capacity (the env's maximum, 3); the number L of
    objects placed comes from the pose clusters (see ``dual.apply_priors``), 1 until clusters exist."""
    ppo: PPOConfig = field(default_factory=lambda: ppo_preset("smoke"))
    """Controller PPO settings (filled from ``preset`` by :func:`resolve_config`)."""
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    """Scene layout generator."""
    frame_value: FrameValueConfig = field(default_factory=FrameValueConfig)
    """Frame value network."""
    prior: PriorConfig = field(default_factory=PriorConfig)
    """Pose priors."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Evaluation of the final most probable layout."""
    warm_start: WarmStartConfig = field(default_factory=WarmStartConfig)
    """Fit of the fresh controller to the reference-PD controller before PPO, as the tracker's
    (see inferact.rl.warm_start): every Table 1 method starts from the same controller."""

    def validate(self) -> None:
        """One-line errors for settings that cannot run (before anything compiles)."""
        from ablations.variants import get_variant

        get_variant(self.variant)
        require(self.hold_steps >= 1, f"hold_steps={self.hold_steps} must be >= 1")
        require(self.window_starts in WINDOW_STARTS,
                f"window_starts={self.window_starts!r} must be one of {', '.join(WINDOW_STARTS)}")
        require(self.frame_value_interval >= 1, f"frame_value_interval={self.frame_value_interval} must be >= 1")
        require(self.env.num_slots >= 1, "layout generation needs env.num_slots >= 1 (the generator fills the slots)")
        require(self.env.layout_mode == "hold", "layout generation needs env.layout_mode=hold (the generator sets the layouts)")
        require(not self.env.anneals_termination, "env.termination_scale_start is annealed by `inferact track train` "
                "only; layout generation keeps the termination bounds fixed (leave it at 1)")
        require(len(self.generator.hidden_sizes) >= 1 and len(self.frame_value.hidden_sizes) >= 1,
                "generator.hidden_sizes and frame_value.hidden_sizes must be non-empty")
        require(self.generator.epochs >= 1 and self.frame_value.steps >= 1, "generator.epochs and frame_value.steps must be >= 1")
        require(self.generator.entropy_coef >= 0 and (self.generator.entropy_coef_start is None or self.generator.entropy_coef_start >= 0),
                "generator.entropy_coef and generator.entropy_coef_start must be >= 0")
        require(isinstance(self.generator.entropy_anneal_steps, int) and self.generator.entropy_anneal_steps >= 0,
                f"generator.entropy_anneal_steps={self.generator.entropy_anneal_steps!r} must be a whole number of env steps >= 0")
        require(1 <= int(self.generator.baseline_bins) <= 64, f"generator.baseline_bins={self.generator.baseline_bins} must be in 1..64")
        require(0.0 <= self.frame_value.decay <= 1.0, f"frame_value.decay={self.frame_value.decay} must be in [0, 1]")
        require(self.prior.alpha >= 0, f"prior.alpha={self.prior.alpha} is a penalty weight and must be >= 0")
        require(self.prior.distance_threshold > 0, "prior.distance_threshold must be > 0")
        require(isinstance(self.prior.height_scale, (int, float)) and 0 <= self.prior.height_scale <= 20,
                f"prior.height_scale={self.prior.height_scale} must be in [0, 20] (metres per metre of height; 0 = off)")
        require(self.prior.seat_depth is None or 0 < self.prior.seat_depth <= 2.0,
                f"prior.seat_depth={self.prior.seat_depth} must be None (support centres) or a depth in (0, 2] metres")
        require(self.curve_points >= 0 and self.curve_interval >= 0,
                f"curve_points={self.curve_points} and curve_interval={self.curve_interval} must be >= 0")
        require(self.generator.placement_margin >= 0 and self.generator.min_half_extent > 0,
                "generator.placement_margin must be >= 0 and generator.min_half_extent > 0")
        self.ppo.validate()
        self.warm_start.validate()


CPU_HOLD_STEPS = 512
"""Control steps a layout is held at the cpu preset: the paper's 512. It was 128 before (4x the generator
updates per hour, when a cell was an hour long), but a window's start resets every env, so no training episode of a
layout run was longer than 128 steps: an episode from frame 0 (the only start evaluation uses) never got past the sit
to the stand-up, and the stand-up was trained only from reference states. SUMMON in physics (a tracker, episodes up to
``env.episode_length`` = 512) learned that stand-up on armchair; Ours never did in 20.8M env steps (paper/protocol.md
row 15). At 512 a window covers a whole cropped sit clip (armchair 412 steps) and cells of ~20M env steps still give the
generator ~150 updates."""
CPU_WINDOW_STARTS = "episode"
"""LayoutConfig.window_starts at the cpu preset: a window's reset draws each env's start as the env's own resets do,
so the cpu preset's frame-0 share (``env.first_frame_start_prob`` = 0.25, CPU_ENV) holds for every episode of a layout
run as for the tracker's and SUMMON in physics' (before: only for the episodes that started after a termination)."""
CPU_BASELINE_BINS = 8
"""Start-time bins of the generator's baseline at the cpu preset (see GeneratorConfig.baseline_bins)."""
CPU_ENTROPY_COEF = 0.05
"""Entropy bonus of the generator's object categorical at the cpu preset (default 0.01). With 256 envs a
window holds ~8 samples per object and advantages are normalised to unit std; the categorical's fixed point is
p_i ~ exp(A_i / coef). At 0.01 it collapsed (p 0.05 -> 0.99 in 80 windows, armchair cell at 7253be7) onto the
object whose placement had converged first, before the others' placements or the controller could tell seats
apart; at 0.2 it stayed near uniform (top p <= 0.08, entropy 3.39 of 3.47 after 16 min, c39f8e2): the objects'
advantages differ by ~0.1-0.2 std this early. 0.05 turns a 0.14-std lead into ~16x the probability of the
rest (paper/protocol.md row 17). Advantages in return units instead (``generator.normalize_advantages=false``,
row 18) kept the categorical spread but tracked worse on the armchair cell, so the preset keeps unit-std ones."""
CPU_SEAT_DEPTH = 0.3
"""prior.seat_depth at the cpu preset: the pose prior puts the pelvis at the middle of a seat's front 0.3 m (0.15 m
behind its front edge; beds excepted) rather than the middle of its top. The middle put the armchair clip's seated
pelvis 0.40 m behind the edge of the Ours cell's coffee table (0.33-0.40 m on an earlier cell's sofa), where no
controller rose from it: tracking 0.45-0.50 and success 0 from 4.9M to 13.9M env steps on a device host
(results/layout_cpu/device_native/2026-12-24_armchair_ours), while SUMMON's kitchen chair, 0.13 m behind its edge,
was risen from (success from 5.7M, 1.00 from 15M). The point moves 0.15 m forward on a coffee table, 0.20 m on a
sofa, 0.05 m on a kitchen chair (paper/protocol.md row 19). Measured on the armchair Ours cell (code 4776614): the
coffee table was placed 0.19 m further back as intended, tracking 0.463 / success 0 at 8.44M env steps (0.505 / 0
before): the depth alone did not bring the stand-up."""
CPU_REST_BY_POSE = True
"""prior.rest_by_pose at the cpu preset: a sitting cluster is compared with every object's front rest point, beds
included, and a lying cluster with every object's support centre, so the point follows the pose and not the
object's class. With beds at their support centre, the armchair Ours cell of code 2611d21 chose ``daybed`` with the
clip's seated pelvis 0.36 m behind its front edge (SUMMON's chair: 0.13 m); all 16 perturbed rollouts ended where
the reference rises, and no evaluation succeeded in 48.5M env steps (paper/protocol.md row 19)."""
CPU_ENTROPY_ANNEAL = (0.2, 5_000_000)
"""(generator.entropy_coef_start, generator.entropy_anneal_steps) at the cpu preset: the entropy bonus starts at
0.2 (where the categorical stays near uniform, row 17) and falls linearly to CPU_ENTROPY_COEF over the first 5M env
steps, so every object is drawn while placements and the controller are young (paper/protocol.md row 21)."""
CPU_PER_OBJECT_STD = True
"""generator.per_object_std at the cpu preset: each object's placement Gaussian has its own learned log-std. With
one shared std the armchair run's yaw std was still 2.6 rad after 4M env steps (every chair scored at random
headings, the coffee table ahead of every chair throughout); with one per object, on a device host's CPUs (code
16e9c48, results/layout_cpu/device_native/2026-12-24_armchair_per_object_std): ``chair_high_seat`` p 0.95 at 2.0M env
steps, placed 0.05 m from the clip's implied support at its heading (0.01 rad), yaw std 0.23 rad. On chair_mo (the
Ours cell, code 4aed88d) it still ended on a backless crate (tracking 0.561, success 0), the backless objects ahead on
mean return from the first million steps (paper/protocol.md row 21)."""
CPU_CURVE_INTERVAL = 150
"""Iterations between ablation-curve points at the cpu preset (1.2M env steps; ~10 points in an hour-long cell)."""

# Per preset: the loop sizes that differ from the paper's (smoke must finish in minutes on 2 CPU cores;
# one slot there, as every object slot adds contact pairs to the MJX step).
PRESET_LOOP = {
    "smoke": {"hold_steps": 8, "frame_value_interval": 2, "env": {"num_slots": 1}, "curve_points": 2,
              "ppo": {"num_envs": 8, "unroll_length": 4, "num_minibatches": 2, "update_epochs": 1,
                      "num_timesteps": 8 * 4 * 6, "log_interval": 1, "checkpoint_interval": 3},
              "frame_value": {"steps": 20},
              "warm_start": SMOKE_WARM_START},
    # the paper's loop over the PPO 'cpu' preset (native backend, a few cores): the paper's window length, window
    # starts drawn as the env's resets, and the generator settings that 256 envs need (paper/protocol.md rows 15-21)
    "cpu": {"env": CPU_ENV, "hold_steps": CPU_HOLD_STEPS, "window_starts": CPU_WINDOW_STARTS,
            "curve_interval": CPU_CURVE_INTERVAL,
            "generator": {"baseline_bins": CPU_BASELINE_BINS, "entropy_coef": CPU_ENTROPY_COEF,
                          "entropy_coef_start": CPU_ENTROPY_ANNEAL[0], "entropy_anneal_steps": CPU_ENTROPY_ANNEAL[1],
                          "per_object_std": CPU_PER_OBJECT_STD},
            "prior": {"seat_depth": CPU_SEAT_DEPTH, "rest_by_pose": CPU_REST_BY_POSE}},
    "paper": {},
}


def resolve_config(config: LayoutConfig, num_objects: int) -> LayoutConfig:
    """Fill the PPO settings from the preset, with the loop sizes of that preset and the run's seed/slots."""
    if config.preset not in PRESET_LOOP:
        raise InferactError(f"unknown preset {config.preset!r}; use one of {', '.join(PRESET_LOOP)}")
    loop = dict(PRESET_LOOP[config.preset])
    ppo = ppo_preset(config.preset).replace(**loop.pop("ppo", {}))
    fv = dataclasses.replace(config.frame_value, **loop.pop("frame_value", {}))
    env = dataclasses.replace(config.env, **loop.pop("env", {}))
    warm = dataclasses.replace(config.warm_start, **loop.pop("warm_start", {}))
    gcfg = dataclasses.replace(config.generator, **loop.pop("generator", {}))
    prior = dataclasses.replace(config.prior, **loop.pop("prior", {}))
    ppo = dataclasses.replace(ppo, seed=config.seed)
    return sync_network(dataclasses.replace(config, ppo=ppo, frame_value=fv, env=env, warm_start=warm, generator=gcfg,
                                            prior=prior, **loop), num_objects)


def sync_network(config: LayoutConfig, num_objects: int) -> LayoutConfig:
    """The controller network's slot count and object rows made to match the env and the object set
    (call again after overrides such as ``env.num_slots=2``)."""
    network = dataclasses.replace(config.ppo.network, num_slots=config.env.num_slots, num_objects=num_objects)
    return dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, network=network))
