"""The controller's observation, exactly as the paper's appendix (pure jax.numpy).

Everything is expressed in the simulated root's heading frame (the world frame
rotated by the root's yaw, origin at the root):

* s^H (125) = root height 1 | root orientation, tangent-normal 6 | root linear
  velocity 3 | root angular velocity 3 | 12 joints' local rotations as
  tangent-normal 72 | 28 DoF velocities | 4 key-body positions relative to the root 12
* s^R (127) = the reference's root position 3 | orientation 6 | linear velocity 3 |
  angular velocity 3 | joint rotations 72 | DoF velocities 28 | key-body
  positions 12, all relative to the simulated root
* scene state = L x [object index, x, y, yaw] (see :func:`inferact.sim.slots.slot_features`)

Joint rotations come from the hinge angles (3-DoF joints: R = Rx Ry Rz; 1-DoF:
about the hinge axis), so no forward kinematics is needed beyond the body
positions the simulator (or the motion library) already has.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from inferact.character import skeleton as sk
from inferact.sim.math import heading_inverse, quat_from_axis_angle, quat_mul, quat_rotate, tan_norm

PROPRIO_DIM = 125
REF_DIM = 127
SLOT_DIM = 4

# (12, 3) DoF index of each joint's hinges in order, -1 padding for 1-DoF joints
_JOINT_DOFS = np.full((sk.NUM_JOINTS, 3), -1, np.int32)
for _j, (_body, _first, _count) in enumerate(sk.JOINT_BODIES):
    _JOINT_DOFS[_j, :_count] = np.arange(_first, _first + _count)
_DOF_AXES = np.array([j.axis for j in sk.JOINTS], np.float32)
_KEY_IDS = np.array(sk.KEY_BODY_IDS, np.int32)


def joint_rotations(hinges: jnp.ndarray) -> jnp.ndarray:
    """Local rotations (12, 4 wxyz) of the 12 joints from the 28 hinge angles."""
    idx = jnp.asarray(np.maximum(_JOINT_DOFS, 0))
    valid = jnp.asarray(_JOINT_DOFS >= 0)
    angles = jnp.where(valid, hinges[idx], 0.0)  # padded hinges contribute the identity
    q = quat_from_axis_angle(jnp.asarray(_DOF_AXES)[idx], angles)  # (12, 3, 4)
    return quat_mul(quat_mul(q[:, 0], q[:, 1]), q[:, 2])


def joint_tan_norm(hinges: jnp.ndarray) -> jnp.ndarray:
    """The 72 joint-rotation features (12 x tangent-normal 6)."""
    return tan_norm(joint_rotations(hinges)).reshape(-1)


def _root_world_angvel(qpos: jnp.ndarray, qvel: jnp.ndarray) -> jnp.ndarray:
    # MuJoCo's free joint reports angular velocity in the body frame
    return quat_rotate(qpos[3:7], qvel[3:6])


def proprioception(qpos: jnp.ndarray, qvel: jnp.ndarray, body_pos: jnp.ndarray) -> jnp.ndarray:
    """s^H (125,) of the simulated character from qpos (35,), qvel (34,), body positions (15, 3)."""
    root_pos, root_quat = qpos[:3], qpos[3:7]
    h_inv = heading_inverse(root_quat)
    keypos = quat_rotate(h_inv, body_pos[_KEY_IDS] - root_pos)
    return jnp.concatenate([
        root_pos[2:3],
        tan_norm(quat_mul(h_inv, root_quat)),
        quat_rotate(h_inv, qvel[:3]),
        quat_rotate(h_inv, _root_world_angvel(qpos, qvel)),
        joint_tan_norm(qpos[7:]),
        qvel[6:],
        keypos.reshape(-1),
    ])


def reference_features(
    sim_qpos: jnp.ndarray, ref_qpos: jnp.ndarray, ref_qvel: jnp.ndarray, ref_body_pos: jnp.ndarray
) -> jnp.ndarray:
    """s^R (127,): the reference state relative to the simulated root (heading frame of the simulated root)."""
    root_pos = sim_qpos[:3]
    h_inv = heading_inverse(sim_qpos[3:7])
    keypos = quat_rotate(h_inv, ref_body_pos[_KEY_IDS] - root_pos)
    return jnp.concatenate([
        quat_rotate(h_inv, ref_qpos[:3] - root_pos),
        tan_norm(quat_mul(h_inv, ref_qpos[3:7])),
        quat_rotate(h_inv, ref_qvel[:3]),
        quat_rotate(h_inv, _root_world_angvel(ref_qpos, ref_qvel)),
        joint_tan_norm(ref_qpos[7:]),
        ref_qvel[6:],
        keypos.reshape(-1),
    ])


def observation_size(num_slots: int) -> int:
    return PROPRIO_DIM + REF_DIM + SLOT_DIM * num_slots


def observation(
    sim_qpos: jnp.ndarray,
    sim_qvel: jnp.ndarray,
    sim_body_pos: jnp.ndarray,
    ref_qpos: jnp.ndarray,
    ref_qvel: jnp.ndarray,
    ref_body_pos: jnp.ndarray,
    slots: jnp.ndarray,
) -> jnp.ndarray:
    """The flat policy input concat(s^H, s^R, slots); the last ``SLOT_DIM * L`` values are the scene state."""
    return jnp.concatenate([
        proprioception(sim_qpos, sim_qvel, sim_body_pos),
        reference_features(sim_qpos, ref_qpos, ref_qvel, ref_body_pos),
        slots,
    ])
