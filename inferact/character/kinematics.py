"""Forward kinematics of the humanoid through MuJoCo (CPU, numpy in / numpy out)."""

from __future__ import annotations

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.mjcf import humanoid_model


def forward_kinematics(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, 15, 3) and orientations (T, 15, 4, wxyz) of the 15 body frames for qpos (T, 35)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    model = humanoid_model()
    data = mujoco.MjData(model)
    pos = np.empty((len(qpos), sk.NUM_BODIES, 3))
    quat = np.empty((len(qpos), sk.NUM_BODIES, 4))
    for t, q in enumerate(qpos):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[1 : sk.NUM_BODIES + 1]
        quat[t] = data.xquat[1 : sk.NUM_BODIES + 1]
    return pos, quat


def geom_poses(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, G, 3) and rotation matrices (T, G, 3, 3) of the humanoid's collision geoms."""
    qpos = np.asarray(qpos, dtype=np.float64)
    model = humanoid_model()
    data = mujoco.MjData(model)
    gids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in sk.GEOM_NAMES]
    pos = np.empty((len(qpos), len(gids), 3))
    mat = np.empty((len(qpos), len(gids), 3, 3))
    for t, q in enumerate(qpos):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        pos[t] = data.geom_xpos[gids]
        mat[t] = data.geom_xmat[gids].reshape(-1, 3, 3)
    return pos, mat
