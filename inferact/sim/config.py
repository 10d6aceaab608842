"""Configuration of the tracking environment (frozen; validated on construction)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from inferact.character import skeleton as sk
from inferact.character.mjcf import PhysicsOptions
from inferact.errors import InferactError
from inferact.sim.reward import RewardWeights
from inferact.sim.slots import MAX_SLOTS

BACKENDS = ("auto", "native", "mjx")

# Every humanoid geom is paired with every object box: arms rest on armrests and lean into backrests (chair_mo's
# left forearm is inside its implied armchair's armrest in 45 of 559 reference frames, within 2 cm in 366;
# scripts/arm_object_contacts.py), and 6 more geoms cost ~3% of an mj_step's CPU time (48 more pairs a slot;
# scripts/physics_stage_profile.py --object-geoms default all). The 12-geom subset ran before 2026-12-22.
DEFAULT_OBJECT_CONTACT_GEOMS = tuple(sk.GEOM_NAMES)


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`inferact.sim.env.TrackingEnv`."""

    num_slots: int = 1
    """Object slots L in the scene (0..3); the observation ends with 4 L scene values."""
    boxes_per_slot: int | None = None
    """Box geoms per slot; None = the largest proxy in the env's object set (fewer boxes, fewer pairs)."""
    physics: PhysicsOptions = field(default_factory=PhysicsOptions)
    """MuJoCo's options (timestep, solver, iterations, line search, friction), written into the MJCF from here."""
    substeps: int = 4
    """Physics steps per control step (4 x 120 Hz = 30 Hz control)."""
    object_contact_geoms: tuple[str, ...] = DEFAULT_OBJECT_CONTACT_GEOMS
    """Humanoid geoms paired with every slot box (pairs = len x boxes_per_slot x num_slots)."""
    floor_contact_geoms: tuple[str, ...] = sk.GEOM_NAMES
    """Humanoid geoms paired with the floor."""
    contact_distance: float = 0.0
    """A humanoid-object pair whose signed distance is below this (metres, <= 0) counts as contact for
    the flag c_t: 0 = touching, the contacts the physics acts on. Positive values are refused: MJX's
    collision functions report no distance for separated geoms, so a 'near' flag could not mean
    the same on both backends."""
    episode_length: int = 512
    """Control steps before a time-limit end (``info['truncation']``)."""
    termination_distance: float = 0.3
    """End the episode when any of hands, feet, head, pelvis is farther than this (metres) from the reference.
    0.3 = the evaluation's success distance, so training ends exactly the episodes evaluation calls failed:
    on proc:sit:0.45 (cpu preset, 30 min) success went from 0.00 at 0.5 m to 0.75 (1.0 at 14 min)."""
    fall_height: float = 0.3
    """End the episode when the pelvis or head is this much (metres) lower than the reference's."""
    max_penetration: float | None = None
    """End the episode when a humanoid geom is more than this (metres) inside an object at the end of a control
    step, after the episode's first ``penetration_grace_steps`` steps; None = never (the paper's rule set).
    MuJoCo's contacts are soft: a reference-state start whose pose overlaps a table top is held there, the
    slab carrying the character from inside at 3.3 cm depth (chair_mo on ``table_dining``,
    ``scripts/penetration_probe.py``), where a seated character on a chair rests 0.1-0.2 cm deep, 0.9 cm at
    most while the reference-PD controller sits down. Evaluation ends such episodes too (paper/protocol.md
    row 20)."""
    penetration_grace_steps: int = 2
    """Control steps at the start of an episode that ``max_penetration`` leaves alone: a reference-state start
    overlaps a well placed seat by up to 3.1 cm, which the contacts push out within two steps (to < 1.1 cm)."""
    termination_scale_start: float = 1.0
    """Training only: both termination bounds (``termination_distance``, ``fall_height``) start at this
    multiple and fall linearly to 1x over ``termination_anneal_timesteps`` env steps (1 = fixed
    bounds). A looser tube lets an episode that lags through a hard transition (lie_down's sit-up)
    go on to the states after it instead of ending there; evaluation always uses the 1x bounds."""
    termination_anneal_timesteps: int = 10_000_000
    """Env steps over which ``termination_scale_start`` falls to 1 (unused when it is 1)."""
    reference_state_init: bool = True
    """Start episodes at a random frame of a random clip; False = frame 0 of a random clip."""
    first_frame_start_prob: float = 0.0
    """With reference state init, the share of episodes that start at frame 0 instead (ASE's
    "hybrid" initialisation). Evaluation starts every episode at frame 0, and a fall there costs the
    whole clip; when the middle of a clip is easier to hold than its opening (armchair: a long
    seated phase), uniform starts leave the opening to 1 frame in the clip's length. 0 = the
    paper's reference state init (paper/protocol.md, row 7c)."""
    focus_start_prob: float = 0.0
    """With reference state init, the share of episodes that start at a uniform time inside
    ``focus_start_window`` instead (after the ``first_frame_start_prob`` share): more samples for a
    clip's hardest stretch (lie_down's get-up) than uniform starts give it. 0 = off."""
    focus_start_window: tuple[float, ...] = ()
    """(start_s, end_s) of the clip time that ``focus_start_prob`` starts in (cut at each clip's end)."""
    init_pos_noise: float = 0.0
    """Uniform noise (+- metres) added to the initial root position x, y, z (0 = exact reference)."""
    init_joint_noise: float = 0.0
    """Uniform noise (+- radians) added to the initial hinge angles (0 = exact reference)."""
    layout_mode: str = "hold"
    """'hold': keep each env's layout across resets (set it with set_layout); 'random': a new random layout per episode."""
    random_layout_radius: float = 1.0
    """'random' mode: placements uniform in [-r, r]^2 around the origin, yaw uniform in [-pi, pi)."""
    reward: RewardWeights = field(default_factory=RewardWeights)
    """Tracking reward weights and scales."""
    backend: str = "auto"
    """Physics backend: 'native' (MuJoCo's C library, threaded, on the CPU), 'mjx' (MuJoCo MJX in
    JAX, for GPUs), or 'auto' (mjx where JAX sees a GPU, else native). Observation, reward,
    termination, resets and the contact flag are the same functions on both."""
    threads: int | None = None
    """Native backend: physics threads (None: every core this process may use)."""

    def __post_init__(self):
        checks = [
            (0 <= self.num_slots <= MAX_SLOTS, f"num_slots must be in 0..{MAX_SLOTS}, got {self.num_slots}"),
            (self.substeps >= 1, f"substeps must be >= 1, got {self.substeps}"),
            (isinstance(self.physics, PhysicsOptions), f"env.physics must be PhysicsOptions, got {type(self.physics).__name__}"),
            (self.episode_length >= 1, f"episode_length must be >= 1, got {self.episode_length}"),
            (self.termination_distance > 0 and self.fall_height > 0, "termination_distance and fall_height must be > 0"),
            (self.termination_scale_start >= 1.0,
             f"env.termination_scale_start must be >= 1 (a multiple of the termination bounds), got {self.termination_scale_start}"),
            (isinstance(self.termination_anneal_timesteps, int) and not isinstance(self.termination_anneal_timesteps, bool)
             and self.termination_anneal_timesteps >= 1,
             f"env.termination_anneal_timesteps must be a positive number of env steps, got {self.termination_anneal_timesteps!r}"),
            (self.max_penetration is None or (isinstance(self.max_penetration, (int, float)) and self.max_penetration > 0),
             f"env.max_penetration must be a depth > 0 in metres (or null for no penetration termination), got {self.max_penetration!r}"),
            (isinstance(self.penetration_grace_steps, int) and not isinstance(self.penetration_grace_steps, bool)
             and self.penetration_grace_steps >= 0,
             f"env.penetration_grace_steps must be an integer >= 0, got {self.penetration_grace_steps!r}"),
            (self.layout_mode in ("hold", "random"), f"layout_mode must be 'hold' or 'random', got {self.layout_mode!r}"),
            (self.init_pos_noise >= 0 and self.init_joint_noise >= 0, "initial-state noise must be >= 0"),
            (0.0 <= self.first_frame_start_prob <= 1.0,
             f"env.first_frame_start_prob must be in [0, 1], got {self.first_frame_start_prob}"),
            (0.0 <= self.focus_start_prob <= 1.0 - self.first_frame_start_prob,
             f"env.focus_start_prob must be in [0, 1 - first_frame_start_prob], got {self.focus_start_prob}"),
            (len(self.focus_start_window) in (0, 2) and (not self.focus_start_window
                                                        or 0.0 <= self.focus_start_window[0] < self.focus_start_window[1]),
             f"env.focus_start_window must be two clip times start_s,end_s with 0 <= start_s < end_s, got {self.focus_start_window}"),
            (self.contact_distance <= 0.0, f"env.contact_distance must be <= 0 (signed distance, 0 = touching), got {self.contact_distance}"),
            (self.backend in BACKENDS, f"env.backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}"),
            (self.threads is None or (isinstance(self.threads, int) and not isinstance(self.threads, bool) and self.threads >= 1),
             f"env.threads must be a positive integer (or unset for all cores), got {self.threads!r}"),
        ]
        for ok, message in checks:
            if not ok:
                raise InferactError(message)

    def resolved(self) -> "EnvConfig":
        """This config with ``backend='auto'`` made concrete (what a run records and compares)."""
        return self if self.backend != "auto" else dataclasses.replace(self, backend=default_backend())

    @property
    def anneals_termination(self) -> bool:
        """Whether training widens the termination bounds at first (the env then carries the scale in its state)."""
        return self.termination_scale_start != 1.0

    def termination_scale(self, env_steps: int) -> float:
        """The termination bounds' multiple after ``env_steps`` training env steps."""
        if not self.anneals_termination:
            return 1.0
        done = min(1.0, env_steps / self.termination_anneal_timesteps)
        return float(self.termination_scale_start + (1.0 - self.termination_scale_start) * done)

    @property
    def control_dt(self) -> float:
        return self.physics.timestep * self.substeps

    def override(self, **changes) -> "EnvConfig":
        """A copy with ``changes``; an unknown key is an error (no silently ignored typos)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise InferactError(f"unknown env config key(s) {unknown}; valid keys: {sorted(names)}")
        return dataclasses.replace(self, **changes)


LEGACY_PHYSICS_KEYS = {"timestep": "timestep", "solver_iterations": "iterations", "ls_iterations": "ls_iterations",
                       "friction": "friction"}
"""``config.json`` env keys of runs from before ``env.physics`` (flat in ``env``) -> their ``env.physics`` names."""


def nest_physics(env: dict) -> dict:
    """An env dict of ``config.json`` with the physics under ``physics`` (older runs kept them flat in ``env``)."""
    env = dict(env)
    physics = dict(env.pop("physics", None) or {})
    for old, new in LEGACY_PHYSICS_KEYS.items():
        if old in env:
            physics.setdefault(new, env.pop(old))
    env["physics"] = physics
    return env


def flat_physics(env: dict) -> dict:
    """The inverse of :func:`nest_physics`: the physics flat in ``env`` under their old names, and the solver left
    out while it is Newton (the one solver before it could be set). Configs are compared and digested in this form,
    so a run from before ``env.physics`` keeps its identity and its published record's digest."""
    env = nest_physics(env)
    physics = dict(env.pop("physics"))
    if physics.get("solver", "Newton") == "Newton":
        physics.pop("solver", None)
    env.update({old: physics.pop(new) for old, new in LEGACY_PHYSICS_KEYS.items() if new in physics})
    env.update(physics)  # a future physics field stays visible rather than silently dropped
    return env


def env_config_from_dict(values: dict) -> EnvConfig:
    """Inverse of ``dataclasses.asdict(EnvConfig)`` as stored in a run folder's ``config.json`` (either form of
    the physics, :func:`nest_physics`)."""
    env = nest_physics(values)
    env["physics"] = PhysicsOptions(**env["physics"])
    env["reward"] = RewardWeights(**env.get("reward", {}))
    for key in ("object_contact_geoms", "floor_contact_geoms"):
        env[key] = tuple(env[key])
    return EnvConfig(**env)


def clip_control_steps(duration_s: float, control_dt: float) -> int:
    """Control steps an episode over a clip of ``duration_s`` seconds takes to reach its end (at least one; the
    epsilon keeps a duration that is a whole number of steps from losing one to float rounding)."""
    return max(1, int(math.floor(duration_s / control_dt + 1e-6)))


def default_backend() -> str:
    """'mjx' when JAX's default device is a GPU, else 'native'."""
    import jax

    return "mjx" if jax.default_backend() in ("gpu", "cuda", "rocm") else "native"

