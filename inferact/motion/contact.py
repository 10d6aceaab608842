"""Kinematic estimate of which bodies rest on something other than the floor.

A body counts as supported in a frame when it is

1. near-static (smoothed speed below ``max_speed``; a sitting pelvis may slide on the seat),
2. clearly above the floor (its lowest geom point higher than ``floor_clearance``,
   so the floor cannot be what holds it), and
3. load-bearing for the pose: pelvis and thighs when sitting; pelvis, torso,
   head and any leg part at the pelvis' level when lying; hands that stay
   planted below the pelvis while it moves over them (vaulting) or that rest
   off the lap in a sit or lie (armrests); feet at rest above the floor
   (a step, a box, a footrest, the bed).

Besides the sit pose of :func:`inferact.motion.crop.pose_labels` (pelvis clearly
below standing height), a *perch* counts as sitting: an upright, near-static
pose whose centre of mass lies clearly outside the support polygon of the
feet cannot stand on its own, so something holds the pelvis up. This catches
high stools (0.6-0.8 m), where the seated pelvis is nearly at standing height
(the pelvis must also be below ``perch_height_ratio`` of standing height, as captured
people standing still can have a CoM a few cm off the model's feet). A sit then
extends over the neighbouring frames in which the pelvis bottom keeps its seated
height (touch-down, sliding back and forth on the seat).

This is what SUMMON-style baselines need as contact bodies; the per-frame flag
fills :attr:`inferact.motion.motion.Motion.contact` of loaded clips.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.kinematics import geom_poses
from inferact.character.mjcf import humanoid_model
from inferact.motion.crop import (
    POSE_LIE,
    POSE_SIT,
    STANDING_PELVIS_HEIGHT,
    WindowConfig,
    _keep_long_runs,
    body_speed,
    pose_labels,
    smooth,
    torso_tilt_deg,
)
from inferact.motion.motion import Motion
from inferact.motion.procedural_checks import centre_of_mass, foot_soles

_IDX = {n: i for i, n in enumerate(sk.BODY_NAMES)}
SIT_BODIES = tuple(_IDX[n] for n in ("pelvis", "right_thigh", "left_thigh"))
LIE_BODIES = tuple(_IDX[n] for n in ("pelvis", "torso", "head"))
LIE_LEG_BODIES = tuple(_IDX[n] for n in ("right_thigh", "left_thigh", "right_shin", "left_shin"))
HAND_BODIES = tuple(_IDX[n] for n in ("right_hand", "left_hand"))
FOOT_BODIES = tuple(_IDX[n] for n in ("right_foot", "left_foot"))


@dataclass(frozen=True)
class ContactConfig:
    """Thresholds of the kinematic contact estimate."""

    max_speed: float = 0.15
    """A supported body moves slower than this (m/s, smoothed over 0.2 s)."""
    floor_clearance: float = 0.08
    """A supported body's lowest point is at least this high above the floor (m)."""
    lie_leg_level: float = 0.15
    """Lying: a leg part rests on the surface when it is at most this much above the pelvis (m)."""
    plant_min_s: float = 0.15
    """Hands / feet must stay planted this long to count as a support."""
    plant_pelvis_speed: float = 0.4
    """Hands / feet outside a sit or lie count only while the pelvis moves faster than this (m/s): vaults, step-ups."""
    plant_hand_below_pelvis: float = 0.1
    """Outside a sit or lie, a supporting hand is at least this far below the pelvis (the body passes over it);
    this rules out the turning points of arm swing while walking."""
    lap_distance: float = 0.15
    """In a sit or lie, a hand closer than this to a thigh axis rests on the person's own lap, not on an object (m)."""
    perch_com_outside: float = 0.03
    """Perch: an upright static pose whose CoM is at least this far outside the feet's support polygon sits (m)."""
    perch_height_ratio: float = 0.975
    """Perch: the pelvis also below this fraction of the standing pelvis height (soft knees at least; the
    captured people standing still can have a CoM a few cm off the model's feet)."""
    seat_height_tol: float = 0.015
    """A sit extends over neighbouring frames whose pelvis bottom stays within this of its seated height (m) ..."""
    seat_vertical_speed: float = 0.1
    """... and moves vertically slower than this (m/s, smoothed over 0.2 s): touch-down, sliding on the seat."""


@dataclass
class ContactEstimate:
    """Estimated non-floor support of a motion."""

    frames: np.ndarray
    """(T,) bool: some body is supported by something other than the floor."""
    parts: np.ndarray
    """(T, 15) bool per body (skeleton order): this body likely rests on something that is not the floor."""
    pose: np.ndarray
    """(T,) int8 pose label from :func:`inferact.motion.crop.pose_labels` (0 none, 1 sit, 2 lie), perches labelled sit."""


def lowest_body_points(qpos: np.ndarray) -> np.ndarray:
    """Height (T, 15) of the lowest point of each body's collision geoms."""
    model = humanoid_model()
    pos, mat = geom_poses(qpos)
    gids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in sk.GEOM_NAMES]
    low = np.empty(pos.shape[:2])
    for k, gid in enumerate(gids):
        size = model.geom_size[gid]
        zrow = np.abs(mat[:, k, 2, :])  # |R_2j|: vertical reach of each local axis
        gtype = model.geom_type[gid]
        if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
            reach = size[0]
        elif gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
            reach = size[0] + zrow[:, 2] * size[1]
        else:  # box
            reach = zrow @ size[:3]
        low[:, k] = pos[:, k, 2] - reach
    owner = [model.geom_bodyid[g] - 1 for g in gids]
    out = np.full((len(qpos), sk.NUM_BODIES), np.inf)
    for k, b in enumerate(owner):
        out[:, b] = np.minimum(out[:, b], low[:, k])
    return out


def _distance_to_thighs(body_pos: np.ndarray, bodies: tuple[int, ...]) -> np.ndarray:
    """Distance (T, len(bodies)) from each body origin to the nearer thigh axis (hip to knee segment)."""
    out = np.full((len(body_pos), len(bodies)), np.inf)
    for thigh, shin in ((_IDX["right_thigh"], _IDX["right_shin"]), (_IDX["left_thigh"], _IDX["left_shin"])):
        a, ab = body_pos[:, thigh], body_pos[:, shin] - body_pos[:, thigh]
        for k, b in enumerate(bodies):
            u = np.clip(np.sum((body_pos[:, b] - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-9), 0.0, 1.0)
            out[:, k] = np.minimum(out[:, k], np.linalg.norm(body_pos[:, b] - (a + u[:, None] * ab), axis=-1))
    return out


def com_outside_feet(qpos: np.ndarray) -> np.ndarray:
    """Horizontal distance (T,) of the centre of mass outside the convex hull of both feet's soles (< 0 inside)."""
    from scipy.spatial import ConvexHull

    com = centre_of_mass(qpos)[:, :2]
    soles = foot_soles(qpos)[..., :2].reshape(len(qpos), -1, 2)
    out = np.empty(len(qpos))
    for t in range(len(qpos)):
        eq = ConvexHull(soles[t]).equations  # n . x + c <= 0 inside, n unit
        out[t] = float(np.max(eq[:, :2] @ com[t] + eq[:, 2]))  # max over edges: exact off an edge, a lower bound off a corner
    return out


def perch_frames(motion: Motion, config: ContactConfig, window_config: WindowConfig) -> np.ndarray:
    """(T,) bool: upright, near-static poses held up by something under the pelvis (CoM clearly off the feet)."""
    pelvis_speed = smooth(body_speed(motion.body_pos, motion.fps)[:, _IDX["pelvis"]], motion.fps, 0.5)
    tilt = smooth(torso_tilt_deg(motion.body_pos), motion.fps, 0.2)
    low_enough = motion.body_pos[:, _IDX["pelvis"], 2] < config.perch_height_ratio * STANDING_PELVIS_HEIGHT
    candidate = (pelvis_speed < window_config.max_pelvis_speed) & (tilt <= window_config.sit_max_tilt_deg) & low_enough
    out = np.zeros(motion.num_frames, dtype=bool)
    idx = np.flatnonzero(candidate)
    if len(idx):
        out[idx] = com_outside_feet(motion.qpos[idx]) >= config.perch_com_outside
    return _keep_long_runs(out, max(1, int(round(window_config.min_hold_s * motion.fps))))


def extend_seated_runs(sit: np.ndarray, pelvis_z: np.ndarray, fps: float, config: ContactConfig) -> np.ndarray:
    """Grow each sit run over the adjacent frames where the pelvis keeps its seated height and does not rise or fall.

    ``pelvis_z`` (T,) is the lowest point of the pelvis geoms (what rests on the seat; unlike the
    root it keeps its height when the pelvis tilts).

    The seat takes the weight from touch-down, when the pelvis stops descending, while the
    pose rules need the body to have settled; sliding back or forward on the seat keeps the
    pelvis height too.
    """
    vz = np.abs(smooth(np.gradient(pelvis_z, 1.0 / fps) if len(pelvis_z) > 1 else np.zeros_like(pelvis_z), fps, 0.2))
    out = sit.copy()
    edges = np.diff(np.concatenate([[0], sit.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        level = np.median(pelvis_z[a:b])
        keep = (np.abs(pelvis_z - level) <= config.seat_height_tol) & (vz < config.seat_vertical_speed)
        while a > 0 and keep[a - 1]:
            a -= 1
        while b < len(sit) and keep[b]:
            b += 1
        out[a:b] = True
    return out


def estimate_contacts(
    motion: Motion, config: ContactConfig = ContactConfig(), window_config: WindowConfig = WindowConfig()
) -> ContactEstimate:
    """Kinematic non-floor contact estimate for a motion (see the module docstring for the rules)."""
    T = motion.num_frames
    pose = pose_labels(motion, window_config)
    speed = body_speed(motion.body_pos, motion.fps)
    low = lowest_body_points(motion.qpos)
    base = (speed < config.max_speed) & (low > config.floor_clearance)
    pelvis_z = motion.body_pos[:, _IDX["pelvis"], 2]
    parts = np.zeros((T, sk.NUM_BODIES), dtype=bool)

    lie = pose == POSE_LIE
    sit = (pose == POSE_SIT) | (perch_frames(motion, config, window_config) & ~lie)
    sit = extend_seated_runs(sit, low[:, _IDX["pelvis"]], motion.fps, config) & ~lie
    pose = np.where(sit, POSE_SIT, pose).astype(np.int8)
    # the pelvis of a seated run may slide on the seat (touch-down, shifting back): the run already
    # holds it at its seated height with no vertical motion, so it needs no speed test
    seated = base.copy()
    seated[:, _IDX["pelvis"]] = low[:, _IDX["pelvis"]] > config.floor_clearance
    for b in SIT_BODIES:
        parts[:, b] |= sit & seated[:, b]
    for b in LIE_BODIES:
        parts[:, b] |= lie & base[:, b]
    for b in LIE_LEG_BODIES:
        parts[:, b] |= lie & base[:, b] & (motion.body_pos[:, b, 2] <= pelvis_z + config.lie_leg_level)

    # planted hands / feet: static above the floor for a while, while the body travels over them
    pelvis_speed = smooth(speed[:, _IDX["pelvis"]], motion.fps, 0.3)
    moving = pelvis_speed > config.plant_pelvis_speed
    min_len = max(1, int(round(config.plant_min_s * motion.fps)))
    off_lap = _distance_to_thighs(motion.body_pos, HAND_BODIES) > config.lap_distance
    for k, b in enumerate(HAND_BODIES):
        below = motion.body_pos[:, b, 2] <= pelvis_z - config.plant_hand_below_pelvis
        parts[:, b] |= _keep_long_runs(base[:, b] & ((moving & below) | ((sit | lie) & off_lap[:, k])), min_len)
    for b in FOOT_BODIES:  # a foot at rest clearly above the floor stands on something (a step, a box, a footrest)
        parts[:, b] |= _keep_long_runs(base[:, b], min_len)
    return ContactEstimate(frames=parts.any(axis=1), parts=parts, pose=pose)
