"""Motion library: flat packing, frame blending (lerp / slerp), clamping, validation."""

from types import SimpleNamespace

import jax
import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.derive import motion_from_qpos
from inferact.motion.library import build_library, frame_index, sample_frame


def _clip(name, T, fps, yaw_rate):
    qpos = np.zeros((T, sk.QPOS_DIM))
    t = np.arange(T) / fps
    yaw = yaw_rate * t
    qpos[:, 0] = 0.5 * t
    qpos[:, 2] = 0.9
    qpos[:, 3], qpos[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    qpos[:, 7 + sk.DOF_NAMES.index("right_knee")] = 0.1 * np.arange(T)
    return motion_from_qpos(name, fps, qpos, contact=np.arange(T) >= T // 2)


@pytest.fixture(scope="module")
def lib_and_clips():
    clips = [_clip("a", 5, 30.0, 1.0), _clip("b", 7, 10.0, -2.0)]
    return build_library(clips), clips


def test_packing(lib_and_clips):
    lib, clips = lib_and_clips
    assert lib.num_motions == 2 and lib.names == ("a", "b")
    np.testing.assert_array_equal(np.asarray(lib.length_starts), [0, 5])
    np.testing.assert_array_equal(np.asarray(lib.num_frames), [5, 7])
    assert lib.qpos.shape == (12, sk.QPOS_DIM) and lib.body_quat.shape == (12, sk.NUM_BODIES, 4)
    np.testing.assert_allclose(np.asarray(lib.duration), [4 / 30, 6 / 10], rtol=1e-6)


def test_exact_frame_blend_and_clamp(lib_and_clips):
    lib, clips = lib_and_clips
    sample = jax.jit(sample_frame)
    b = clips[1]
    exact = sample(lib, 1, 3 / 10.0)
    np.testing.assert_allclose(np.asarray(exact.qpos), b.qpos[3], atol=1e-5)
    np.testing.assert_allclose(np.asarray(exact.body_pos), b.body_pos[3], atol=1e-5)
    mid = sample(lib, 1, 3.5 / 10.0)
    lerp = 0.5 * (b.qpos[3] + b.qpos[4])
    np.testing.assert_allclose(np.asarray(mid.qpos[:3]), lerp[:3], atol=1e-5)
    np.testing.assert_allclose(np.asarray(mid.qpos[7:]), lerp[7:], atol=1e-5)
    np.testing.assert_allclose(np.asarray(mid.qvel), 0.5 * (b.qvel[3] + b.qvel[4]), atol=1e-4)
    yaw = -2.0 * 0.35  # slerp of two yaw rotations is the mid yaw, not a normalised lerp of something else
    np.testing.assert_allclose(np.asarray(mid.qpos[3:7]), [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], atol=1e-5)
    assert abs(float(np.linalg.norm(mid.body_quat, axis=-1).max()) - 1.0) < 1e-5
    assert bool(mid.contact) == bool(b.contact[4])  # nearest frame (alpha = 0.5 rounds up)
    end = sample(lib, 1, 100.0)
    np.testing.assert_allclose(np.asarray(end.qpos), b.qpos[-1], atol=1e-5)
    start = sample(lib, 0, -1.0)
    np.testing.assert_allclose(np.asarray(start.qpos), clips[0].qpos[0], atol=1e-5)
    assert int(frame_index(lib, 1, 0.34)) == 3 and int(frame_index(lib, 0, 9.0)) == 4


def test_motion_that_does_not_fit_the_humanoid_is_a_one_line_error():
    bad = SimpleNamespace(name="bad", fps=30.0, qpos=np.zeros((4, 30)), qvel=np.zeros((4, 34)),
                          body_pos=np.zeros((4, 15, 3)), contact=np.zeros(4, bool))
    with pytest.raises(InferactError, match="does not fit the 28-DoF humanoid") as err:
        build_library([bad])
    assert "\n" not in str(err.value)
    with pytest.raises(InferactError, match="no motions"):
        build_library([])


def test_real_clip_round_trip(shared_data):
    from inferact.motion.load import load_ase

    walk, _ = load_ase(shared_data / "motions" / "walk.npy")
    lib = build_library([walk])
    t = 10 / walk.fps
    frame = sample_frame(lib, 0, t)
    np.testing.assert_allclose(np.asarray(frame.qpos), walk.qpos[10], atol=1e-4)
    np.testing.assert_allclose(np.asarray(frame.body_pos), walk.body_pos[10], atol=1e-4)
    assert float(lib.duration[0]) == pytest.approx(walk.duration, rel=1e-6)
