"""Derive velocities and body positions from a qpos trajectory (shared by every loader and generator)."""

from __future__ import annotations

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.kinematics import forward_kinematics
from inferact.character.mjcf import humanoid_model
from inferact.motion.motion import GroundTruthObject, Motion


def qvel_from_qpos(qpos: np.ndarray, fps: float) -> np.ndarray:
    """Central finite differences on the configuration manifold (one-sided at the ends).

    Uses ``mj_differentiatePos`` so the free joint's angular velocity is in MuJoCo's
    convention (body-local frame), matching what the simulator reports.
    """
    model = humanoid_model()
    T = len(qpos)
    qvel = np.zeros((T, sk.QVEL_DIM))
    if T < 2:
        return qvel
    dt = 1.0 / fps
    for t in range(T):
        a, b = max(t - 1, 0), min(t + 1, T - 1)
        mujoco.mj_differentiatePos(model, qvel[t], (b - a) * dt, qpos[a], qpos[b])
    return qvel


def motion_from_qpos(
    name: str,
    fps: float,
    qpos: np.ndarray,
    contact: np.ndarray | None = None,
    source: str = "",
    layout: list[GroundTruthObject] | None = None,
    contact_gt: np.ndarray | None = None,
) -> Motion:
    """Build a :class:`Motion` from qpos (T, 35): normalises root quaternions, adds qvel and FK body positions."""
    qpos = np.array(qpos, dtype=np.float64)
    quat = qpos[:, 3:7]
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    # keep the quaternion sign continuous so finite differences never see a 2*pi jump
    for t in range(1, len(quat)):
        if np.dot(quat[t], quat[t - 1]) < 0:
            quat[t] = -quat[t]
    body_pos, _ = forward_kinematics(qpos)
    contact = np.zeros(len(qpos), bool) if contact is None else np.asarray(contact, bool)
    return Motion(
        name=name,
        fps=float(fps),
        qpos=qpos,
        qvel=qvel_from_qpos(qpos, fps),
        body_pos=body_pos,
        contact=contact,
        source=source,
        layout=list(layout or []),
        contact_gt=None if contact_gt is None else np.asarray(contact_gt, bool),
    )
