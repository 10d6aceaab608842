"""Tracking reward: perfect tracking gives every term 1, and a constructed state matches a hand computation."""

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.sim.reward import TERMS, RewardWeights, tracking_reward


def _state(rng):
    qpos = rng.normal(size=sk.QPOS_DIM)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    return qpos, rng.normal(size=sk.QVEL_DIM), rng.normal(size=(sk.NUM_BODIES, 3))


def test_perfect_tracking_gives_every_term_one():
    qpos, qvel, body = _state(np.random.default_rng(0))
    total, terms = tracking_reward(qpos, qvel, body, qpos, qvel, body)
    assert set(terms) == set(TERMS)
    for name, value in terms.items():
        assert float(value) == pytest.approx(1.0, abs=1e-6), name
    w = RewardWeights()
    # the paper's weights sum to 0.95, so perfect tracking scores 0.95
    expected = w.w_root_pos + w.w_root_rot + w.w_root_vel + w.w_joint_pos + w.w_joint_vel + w.w_key_pos
    assert expected == pytest.approx(0.95)
    assert float(total) == pytest.approx(expected, abs=1e-6)


def test_reward_matches_hand_computation():
    ref_qpos, ref_qvel, ref_body = _state(np.random.default_rng(1))
    ref_qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    qpos, qvel, body = ref_qpos.copy(), ref_qvel.copy(), ref_body.copy()
    qpos[:3] += (0.1, 0.0, 0.0)  # root position error 0.1 m
    qpos[3:7] = (np.cos(0.1), 0.0, 0.0, np.sin(0.1))  # root rotated 0.2 rad about z
    qvel[:3] += (0.0, 0.5, 0.0)  # root velocity error 0.5 m/s
    qpos[7 + 3] += 0.5  # one hinge off by 0.5 rad
    qvel[6 + 10] += 2.0  # one hinge rate off by 2 rad/s
    body[sk.KEY_BODY_IDS[2]] += (0.0, 0.0, 0.2)  # one key body off by 0.2 m -> mean 0.05 m
    body[sk.BODY_NAMES.index("torso")] += 5.0  # not a key body: must not matter
    total, terms = tracking_reward(qpos, qvel, body, ref_qpos, ref_qvel, ref_body)
    hand = {
        "root_pos": np.exp(-10 * 0.1),
        "root_rot": np.exp(-5 * 0.2),
        "root_vel": np.exp(-1 * 0.5),
        "joint_pos": np.exp(-2 * 0.25),
        "joint_vel": np.exp(-0.1 * 4.0),
        "key_pos": np.exp(-10 * 0.05),
    }
    for name, value in hand.items():
        assert float(terms[name]) == pytest.approx(value, rel=1e-4), name
    weights = {"root_pos": 0.2, "root_rot": 0.05, "root_vel": 0.05, "joint_pos": 0.45, "joint_vel": 0.05, "key_pos": 0.15}
    assert float(total) == pytest.approx(sum(weights[k] * hand[k] for k in hand), rel=1e-4)
