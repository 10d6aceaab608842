"""The tracking reward r_t of Eq. (1) with the appendix's terms, scales and weights (pure jax.numpy).

Note: the paper's weights sum to 0.95, so perfect tracking gives r_t = 0.95 (every
term is 1). We keep the published weights unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from inferact.character import skeleton as sk
from inferact.sim.math import quat_angle_between

_KEY_IDS = np.array(sk.KEY_BODY_IDS, np.int32)
TERMS = ("root_pos", "root_rot", "root_vel", "joint_pos", "joint_vel", "key_pos")


@dataclass(frozen=True)
class RewardWeights:
    """Weights w and scales k of r = sum_i w_i exp(-k_i * error_i) (defaults: the paper's appendix)."""

    w_root_pos: float = 0.2
    """w^p, root position term."""
    w_root_rot: float = 0.05
    """w^o, root orientation term."""
    w_root_vel: float = 0.05
    """w^v, root linear velocity term."""
    w_joint_pos: float = 0.45
    """w^jp, DoF position term."""
    w_joint_vel: float = 0.05
    """w^jv, DoF velocity term."""
    w_key_pos: float = 0.15
    """w^k, key-body position term."""
    k_root_pos: float = 10.0
    """Scale of ||p - p^|| (metres)."""
    k_root_rot: float = 5.0
    """Scale of the root rotation difference angle (radians)."""
    k_root_vel: float = 1.0
    """Scale of ||v - v^|| (m/s)."""
    k_joint_pos: float = 2.0
    """Scale of sum (q - q^)^2 over the 28 DoFs."""
    k_joint_vel: float = 0.1
    """Scale of sum (qdot - qdot^)^2 over the 28 DoFs."""
    k_key_pos: float = 10.0
    """Scale of the mean key-body position error (metres) over hands and feet."""


def tracking_reward(
    sim_qpos: jnp.ndarray,
    sim_qvel: jnp.ndarray,
    sim_body_pos: jnp.ndarray,
    ref_qpos: jnp.ndarray,
    ref_qvel: jnp.ndarray,
    ref_body_pos: jnp.ndarray,
    weights: RewardWeights = RewardWeights(),
) -> tuple[jnp.ndarray, dict[str, jnp.ndarray]]:
    """r_t (scalar) and each term in [0, 1] (keys :data:`TERMS`) for one simulated state vs its reference."""
    w = weights
    e_p = jnp.linalg.norm(sim_qpos[:3] - ref_qpos[:3])
    e_o = quat_angle_between(sim_qpos[3:7], ref_qpos[3:7])
    e_v = jnp.linalg.norm(sim_qvel[:3] - ref_qvel[:3])
    e_jp = jnp.sum(jnp.square(sim_qpos[7:] - ref_qpos[7:]))
    e_jv = jnp.sum(jnp.square(sim_qvel[6:] - ref_qvel[6:]))
    e_k = jnp.mean(jnp.linalg.norm(sim_body_pos[_KEY_IDS] - ref_body_pos[_KEY_IDS], axis=-1))
    terms = {
        "root_pos": jnp.exp(-w.k_root_pos * e_p),
        "root_rot": jnp.exp(-w.k_root_rot * e_o),
        "root_vel": jnp.exp(-w.k_root_vel * e_v),
        "joint_pos": jnp.exp(-w.k_joint_pos * e_jp),
        "joint_vel": jnp.exp(-w.k_joint_vel * e_jv),
        "key_pos": jnp.exp(-w.k_key_pos * e_k),
    }
    total = (
        w.w_root_pos * terms["root_pos"]
        + w.w_root_rot * terms["root_rot"]
        + w.w_root_vel * terms["root_vel"]
        + w.w_joint_pos * terms["joint_pos"]
        + w.w_joint_vel * terms["joint_vel"]
        + w.w_key_pos * terms["key_pos"]
    )
    return total, terms
