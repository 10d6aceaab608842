"""Kinematic non-floor contact estimate: synthetic poses and the shared real clips."""

from __future__ import annotations

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.motion.contact import estimate_contacts, lowest_body_points
from inferact.motion.derive import motion_from_qpos
from inferact.motion.load import load_motion_report

IDX = {n: i for i, n in enumerate(sk.BODY_NAMES)}


def standing_qpos(T: int, height: float = 0.0) -> np.ndarray:
    """A static upright pose with its feet ``height`` above the floor."""
    qpos = np.zeros((T, sk.QPOS_DIM))
    qpos[:, 3] = 1.0
    qpos[:, 2] = 1.0
    low = lowest_body_points(qpos[:1])[0, [IDX["right_foot"], IDX["left_foot"]]].min()
    qpos[:, 2] += height - low
    return qpos


def test_standing_on_the_floor_has_no_contact():
    est = estimate_contacts(motion_from_qpos("stand", 30.0, standing_qpos(60)))
    assert est.parts.shape == (60, 15) and est.frames.shape == (60,)
    assert not est.frames.any()


def test_standing_on_a_box_supports_the_feet_only():
    est = estimate_contacts(motion_from_qpos("box", 30.0, standing_qpos(60, height=0.4)))
    feet = [IDX["right_foot"], IDX["left_foot"]]
    assert est.parts[:, feet].all()
    assert not np.delete(est.parts, feet, axis=1).any()
    assert est.frames.all()


def test_moving_feet_above_the_floor_are_not_supported():
    qpos = standing_qpos(60, height=0.4)
    qpos[:, 0] = np.linspace(0, 3.0, 60)  # sliding at 1.5 m/s: not at rest, so not resting on anything
    assert not estimate_contacts(motion_from_qpos("slide", 30.0, qpos)).frames.any()


def test_procedural_sit_contacts_pelvis_and_thighs():
    procedural = pytest.importorskip("inferact.motion.procedural")
    motion = procedural.synthesize("sit", 0.45, seed=0, fps=30.0)
    est = estimate_contacts(motion)
    assert est.frames.any()
    seated = est.frames
    for name in ("pelvis", "right_thigh", "left_thigh"):
        assert est.parts[seated, IDX[name]].mean() > 0.5, name
    if motion.contact_gt is not None:
        # the estimate should mostly agree with the generator's labels
        agree = np.mean(est.frames == motion.contact_gt)
        assert agree > 0.7, agree


@pytest.fixture(scope="module")
def real(shared_data):
    out = {}
    for name in ("armchair", "chair_mo", "lie_down", "lie_down_2", "walk", "two_feet_jump", "jump_over_obstacle"):
        motion, report = load_motion_report(shared_data / "motions" / f"{name}.npy")
        out[name] = (motion, report, estimate_contacts(motion))
    return out


def _inside(motion, window):
    t = np.arange(motion.num_frames) / motion.fps
    return (t >= window.start_s) & (t <= window.end_s)


@pytest.mark.parametrize("name, kind", [("armchair", "sit"), ("chair_mo", "sit"), ("lie_down", "lie"), ("lie_down_2", "lie")])
def test_real_interactions_have_contacts_inside_their_window(real, name, kind):
    motion, report, est = real[name]
    window = report.windows[0]
    assert window.kind == kind
    inside = _inside(motion, window)
    assert est.frames[inside].sum() >= 5 * motion.fps  # several seconds of support
    assert est.frames[~inside].sum() <= 0.02 * (~inside).sum()  # (almost) none while walking
    assert np.array_equal(motion.contact, est.frames)  # loaded clips carry the estimate
    supported = est.frames
    if kind == "sit":
        assert est.parts[supported, IDX["pelvis"]].mean() > 0.8
        assert est.parts[supported][:, [IDX["torso"], IDX["head"]]].sum() == 0
    else:
        for name_ in ("pelvis", "torso"):
            assert est.parts[supported, IDX[name_]].mean() > 0.6, name_


@pytest.mark.parametrize("name", ["walk", "two_feet_jump"])
def test_real_no_object_clips_have_no_contacts(real, name):
    motion, _, est = real[name]
    assert not est.frames.any()
    assert not motion.contact.any()


def _iou(a, b):
    return (a & b).sum() / max(1, (a | b).sum())


@pytest.mark.parametrize("kind,height,seed", [("sit", 0.25, 0), ("sit", 0.45, 1), ("sit", 0.6, 2), ("sit", 0.75, 0),
                                              ("sit", 0.8, 1), ("lie", 0.2, 0), ("lie", 0.5, 1)])
def test_procedural_contact_frames_match_ground_truth(kind, height, seed):
    """Every seat height, high stools included (there the pelvis is nearly at standing height: perch rule)."""
    procedural = pytest.importorskip("inferact.motion.procedural")
    motion = procedural.synthesize(kind, height, seed=seed)
    est = estimate_contacts(motion)
    assert _iou(est.frames, motion.contact_gt) >= 0.7, _iou(est.frames, motion.contact_gt)
    assert est.parts[est.frames, IDX["pelvis"]].mean() > 0.8
