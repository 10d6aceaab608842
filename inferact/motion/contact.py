"""Kinematic estimate of which bodies rest on something other than the floor.

A body counts as supported in a frame when it is

1. near-static (smoothed speed below ``max_speed``),
2. clearly above the floor (its lowest geom point higher than ``floor_clearance``,
   so the floor cannot be what holds it), and
3. load-bearing for the pose: pelvis and thighs when sitting; pelvis, torso,
   head and any leg part at the pelvis' level when lying; hands that stay
   planted below the pelvis while it moves over them (vaulting) or that rest
   off the lap in a sit or lie (armrests); feet at rest above the floor
   (a step, a box, a footrest, the bed).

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
from inferact.motion.crop import POSE_LIE, POSE_SIT, WindowConfig, _keep_long_runs, body_speed, pose_labels, smooth
from inferact.motion.motion import Motion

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


@dataclass
class ContactEstimate:
    """Estimated non-floor support of a motion."""

    frames: np.ndarray
    """(T,) bool: some body is supported by something other than the floor."""
    parts: np.ndarray
    """(T, 15) bool per body (skeleton order): this body likely rests on something that is not the floor."""
    pose: np.ndarray
    """(T,) int8 pose label from :func:`inferact.motion.crop.pose_labels` (0 none, 1 sit, 2 lie)."""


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

    sit, lie = pose == POSE_SIT, pose == POSE_LIE
    for b in SIT_BODIES:
        parts[:, b] |= sit & base[:, b]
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
