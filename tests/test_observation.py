"""Observation blocks: sizes and content on constructed states (heading frame, 6D joints vs MuJoCo FK)."""

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.character.kinematics import forward_kinematics
from inferact.sim import observation as ob
from inferact.sim.slots import slot_features

YAW = np.pi / 2


def _quat_yaw(yaw):
    return np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])


def _mat(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _tan_norm(R):
    return np.concatenate([R[:, 0], R[:, 2]])


@pytest.fixture(scope="module")
def state():
    qpos = np.zeros(sk.QPOS_DIM)
    qpos[:3] = (0.3, -0.2, 0.9)
    qpos[3:7] = _quat_yaw(YAW)  # facing world +y
    rng = np.random.default_rng(0)
    qpos[7:] = rng.uniform(0.3 * sk.DOF_LOW, 0.3 * sk.DOF_HIGH)
    qvel = np.zeros(sk.QVEL_DIM)
    qvel[:3] = (0.0, 1.0, 0.2)  # forward in the heading frame, slightly up
    qvel[3:6] = (0.0, 0.0, 0.5)  # yaw rate (body frame = world here since the root only yaws)
    qvel[6:] = np.arange(sk.NUM_DOF) * 0.1
    body_pos, body_quat = forward_kinematics(qpos[None])
    return qpos, qvel, body_pos[0], body_quat[0]


def test_constants():
    assert (ob.PROPRIO_DIM, ob.REF_DIM, ob.SLOT_DIM) == (125, 127, 4)
    assert ob.observation_size(1) == 256 and ob.observation_size(3) == 264


def test_proprioception_blocks(state):
    qpos, qvel, body_pos, body_quat = state
    s = np.asarray(ob.proprioception(qpos, qvel, body_pos))
    assert s.shape == (125,)
    np.testing.assert_allclose(s[0], 0.9, atol=1e-6)
    np.testing.assert_allclose(s[1:7], [1, 0, 0, 0, 0, 1], atol=1e-6)  # root = heading frame
    np.testing.assert_allclose(s[7:10], [1.0, 0.0, 0.2], atol=1e-6)
    np.testing.assert_allclose(s[10:13], [0.0, 0.0, 0.5], atol=1e-6)
    # joint rotations against MuJoCo FK: local rotation = parent^T child
    expected = []
    for body, _, _ in sk.JOINT_BODIES:
        parent = sk.BODY_PARENTS[body]
        expected.append(_tan_norm(_mat(body_quat[parent]).T @ _mat(body_quat[body])))
    np.testing.assert_allclose(s[13:85], np.concatenate(expected), atol=1e-5)
    np.testing.assert_allclose(s[85:113], qvel[6:], atol=1e-6)
    R_heading = _mat(_quat_yaw(YAW))
    keypos = (body_pos[list(sk.KEY_BODY_IDS)] - qpos[:3]) @ R_heading  # world -> heading frame
    np.testing.assert_allclose(s[113:125], keypos.reshape(-1), atol=1e-5)


def test_reference_blocks(state):
    qpos, qvel, body_pos, _ = state
    ref_qpos, ref_qvel, ref_body = qpos.copy(), qvel.copy(), body_pos.copy()
    ref_qpos[:3] += (1.0, 0.0, 0.0)  # world +x is the simulated root's right (-y in the heading frame)
    ref_body += (1.0, 0.0, 0.0)
    ref_qpos[3:7] = _quat_yaw(YAW + 0.3)
    ref_qvel[:3] = (1.0, 0.0, 0.0)
    s = np.asarray(ob.reference_features(qpos, ref_qpos, ref_qvel, ref_body))
    assert s.shape == (127,)
    np.testing.assert_allclose(s[0:3], [0.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(s[3:9], _tan_norm(_mat(_quat_yaw(0.3))), atol=1e-6)
    np.testing.assert_allclose(s[9:12], [0.0, -1.0, 0.0], atol=1e-6)
    p = np.asarray(ob.proprioception(qpos, qvel, body_pos))
    np.testing.assert_allclose(s[15:87], p[13:85], atol=1e-6)  # same hinges -> same joint features
    np.testing.assert_allclose(s[87:115], ref_qvel[6:], atol=1e-6)
    np.testing.assert_allclose(s[115:127], p[113:125] + np.tile([0.0, -1.0, 0.0], 4), atol=1e-5)


def test_full_observation_layout(state):
    qpos, qvel, body_pos, _ = state
    ids = np.array([2, -1])
    q = np.array([[0.5, 1.0, 0.25], [0.0, 0.0, 0.0]])
    slots = slot_features(ids, q)
    obs = np.asarray(ob.observation(qpos, qvel, body_pos, qpos, qvel, body_pos, slots))
    assert obs.shape == (ob.observation_size(2),)
    np.testing.assert_allclose(obs[-8:], [2, 0.5, 1.0, 0.25, -1, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(obs[125:128], 0.0, atol=1e-6)  # reference root at the simulated root
