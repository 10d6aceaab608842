"""Motion loading: rotation maths, ASE conversion, resampling, ground offset, npz round trip, crop windows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion import ase
from inferact.motion import rotations as rot
from inferact.motion.crop import crop_time, interaction_windows
from inferact.motion.derive import motion_from_qpos
from inferact.motion.load import load_motion, load_motion_report, load_npz, lowest_foot_point
from inferact.motion.motion import GroundTruthObject, save_npz
from inferact.motion.resample import sample_times, slerp_frames
from ase_files import write_skeleton_motion
from motion_checks import euler_xyz_to_matrix, hinge_angle_twist

FOOT_BOX = {g.name: g for b in sk.BODIES for g in b.geoms if g.name in ("right_foot", "left_foot")}


def smooth_qpos(T: int, fps: float, seed: int = 0) -> np.ndarray:
    """A smooth in-range qpos track: root walking along x, hinges oscillating inside their ranges."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps
    qpos = np.zeros((T, sk.QPOS_DIM))
    qpos[:, 0] = 0.8 * t
    qpos[:, 1] = 0.1 * np.sin(t)
    qpos[:, 2] = 0.95 + 0.02 * np.sin(4 * t)
    yaw = 0.3 * np.sin(0.7 * t)
    qpos[:, 3], qpos[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    mid, half = (sk.DOF_HIGH + sk.DOF_LOW) / 2, (sk.DOF_HIGH - sk.DOF_LOW) / 2
    phase, freq = rng.uniform(0, 2 * np.pi, sk.NUM_DOF), rng.uniform(0.5, 2.0, sk.NUM_DOF)
    qpos[:, 7:] = mid + 0.6 * half * np.sin(freq * t[:, None] + phase)
    return qpos


def numpy_fk(local_rotation: np.ndarray, root_translation: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Body positions (T, 15, 3) from a SkeletonMotion: global rot = parent * local, pos = parent + parent_rot @ offset."""
    R = rot.quat_to_matrix(local_rotation)
    G = np.empty_like(R)
    P = np.empty(R.shape[:2] + (3,))
    for i, p in enumerate(sk.BODY_PARENTS):
        if p < 0:
            G[:, i], P[:, i] = R[:, i], root_translation
        else:
            G[:, i] = G[:, p] @ R[:, i]
            P[:, i] = P[:, p] + G[:, p] @ offsets[i]
    return P, G


def numpy_lowest_foot(P: np.ndarray, G: np.ndarray) -> float:
    low = np.inf
    for name, body in (("right_foot", 11), ("left_foot", 14)):
        g = FOOT_BOX[name]
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        corners = np.asarray(g.pos) + signs * np.asarray(g.size)  # foot geom frame = body frame + offset
        z = P[:, body, 2][:, None] + np.einsum("tj,cj->tc", G[:, body, 2, :], corners)
        low = min(low, float(z.min()))
    return low


# ---------------------------------------------------------------- rotations


def test_euler_xyz_both_branches_are_exact():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-np.pi, np.pi, (500, 3))
    R = euler_xyz_to_matrix(angles)
    first, second = rot.matrix_to_euler_xyz(R)
    assert np.abs(euler_xyz_to_matrix(first) - R).max() < 1e-12
    assert np.abs(euler_xyz_to_matrix(second) - R).max() < 1e-12
    assert np.all(np.abs(first[:, 1]) <= np.pi / 2 + 1e-12)
    # the matrix is Rx(a) Ry(b) Rz(c): check one hand-computed case
    R1 = euler_xyz_to_matrix(np.array([np.pi / 2, 0.0, 0.0]))
    assert np.allclose(R1 @ [0, 1, 0], [0, 0, 1])


def test_quaternion_matrix_roundtrip_and_slerp():
    rng = np.random.default_rng(2)
    q = rot.normalize(rng.normal(size=(200, 4)))
    q = np.where(q[:, 3:4] < 0, -q, q)
    assert np.abs(rot.matrix_to_quat(rot.quat_to_matrix(q)) - q).max() < 1e-12
    # slerp halfway between identity and a 90 deg turn about z is a 45 deg turn
    q0 = np.array([0, 0, 0, 1.0])
    q1 = np.array([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    mid = rot.slerp(q0, q1, 0.5)
    assert np.allclose(mid, [0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)])
    assert np.allclose(rot.slerp(q0, -q1, 0.5), mid)  # short arc regardless of sign


def test_hinge_projection_recovers_pure_hinge():
    a = np.linspace(-2.5, 2.5, 11)
    assert np.allclose(rot.hinge_angle_projection(rot.rot_y(a), 1), a)
    assert np.allclose(hinge_angle_twist(rot.matrix_to_quat(rot.rot_y(a)), 1), a)


# ------------------------------------------------------------ ASE conversion


def test_hinge_conversion_inverts_local_rotations():
    qpos = smooth_qpos(120, 30.0)
    conv = ase.hinges_from_local_rotations(ase.local_rotations_from_qpos(qpos))
    assert conv.out_of_range_frames == 0 and not conv.clipped
    assert np.abs(conv.dof - qpos[:, 7:]).max() < 1e-9


def test_hinge_conversion_handles_hip_flexion_past_90_degrees():
    qpos = smooth_qpos(60, 30.0)
    hip_y = sk.DOF_NAMES.index("right_hip_y")
    qpos[:, 7 + hip_y] = np.linspace(-0.5, -2.3, 60)  # 130 deg of flexion: outside the principal Euler branch
    conv = ase.hinges_from_local_rotations(ase.local_rotations_from_qpos(qpos))
    assert np.abs(conv.dof - qpos[:, 7:]).max() < 1e-9
    assert np.abs(np.diff(conv.dof, axis=0)).max() < 0.2  # continuous


def test_out_of_range_angles_are_reported_and_kept_exact_only_on_request():
    qpos = smooth_qpos(60, 30.0)
    knee = sk.DOF_NAMES.index("left_knee")
    qpos[10:20, 7 + knee] = -0.3  # knees do not bend backwards
    local = ase.local_rotations_from_qpos(qpos)
    kept = ase.hinges_from_local_rotations(local, ranges="exact")
    assert kept.out_of_range_frames == 10 and kept.worst_dof == "left_knee" and not kept.clipped
    assert np.isclose(kept.dof[15, knee], -0.3)
    for mode in ("fit", "clip"):  # a single hinge's closest in-range rotation is its clipped angle
        conv = ase.hinges_from_local_rotations(local, ranges=mode)
        assert conv.clipped and conv.out_of_range_frames == 10
        assert np.all(conv.dof >= sk.DOF_LOW - 1e-12) and np.all(conv.dof <= sk.DOF_HIGH + 1e-12)
        assert np.isclose(conv.dof[15, knee], 0.0)
    with pytest.raises(InferactError, match="joint-range mode"):
        ase.hinges_from_local_rotations(local, ranges="bogus")


def test_a_hip_past_its_range_near_gimbal_lock_is_fitted_by_an_equivalent_in_range_pose():
    """A flexed hip (y near -90 deg) with x past its limit: x and z trade off there, so an in-range
    pose puts the foot where the exact one does, where clipping x alone moves it by decimetres
    (lie_down's lying hips). The fitted track stays continuous."""
    from inferact.character.kinematics import forward_kinematics

    qpos = smooth_qpos(60, 30.0)
    hip = [sk.DOF_NAMES.index(f"right_hip_{a}") for a in "xyz"]
    qpos[:, 7 + hip[0]] = np.linspace(-0.9, -1.4, 60)  # range -60..15 deg: past it from frame ~10
    qpos[:, 7 + hip[1]] = -1.45
    qpos[:, 7 + hip[2]] = np.linspace(0.2, -0.2, 60)
    local = ase.local_rotations_from_qpos(qpos)
    foot = sk.BODY_NAMES.index("right_foot")
    exact_foot = forward_kinematics(qpos)[0][:, foot]

    def foot_error(mode):
        conv = ase.hinges_from_local_rotations(local, ranges=mode)
        q = qpos.copy()
        q[:, 7:] = conv.dof
        return conv, np.linalg.norm(forward_kinematics(q)[0][:, foot] - exact_foot, axis=-1)

    fitted, fit_err = foot_error("fit")
    _, clip_err = foot_error("clip")
    assert fitted.out_of_range_frames > 30
    assert np.all(fitted.dof >= sk.DOF_LOW - 1e-9) and np.all(fitted.dof <= sk.DOF_HIGH + 1e-9)
    assert fit_err.max() < 0.03 and clip_err.max() > 0.1, (fit_err.max(), clip_err.max())
    assert np.abs(np.diff(fitted.dof[:, hip], axis=0)).max() < 0.1  # continuous


def test_synthetic_ase_file_loads_exactly_with_ground_offset(tmp_path):
    qpos = smooth_qpos(91, 60.0)  # 1.5 s at 60 fps
    path = tmp_path / "synthetic.npy"
    write_skeleton_motion(path, qpos, fps=60)
    motion, report = load_motion_report(path, fps=30.0)
    assert motion.num_frames == 46 and motion.fps == 30.0
    ref = qpos[::2].copy()
    assert np.allclose(motion.qpos[:, 7:], ref[:, 7:], atol=2e-6)  # float32 file
    assert np.isclose(report.ground_offset, -lowest_foot_point(ref), atol=1e-5)
    assert np.allclose(motion.qpos[:, 2], ref[:, 2] + report.ground_offset, atol=1e-6)
    assert abs(lowest_foot_point(motion.qpos)) < 1e-9


def test_resampling_slerps_between_frames():
    q = np.stack([[0, 0, 0, 1.0], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]])[:, None]  # (2, 1, 4) at 1 fps
    times = sample_times(2, 1.0, 4.0)
    assert np.allclose(times, [0, 0.25, 0.5, 0.75, 1.0])
    out = slerp_frames(q, 1.0, times)[:, 0]
    yaw = 2 * np.arctan2(out[:, 2], out[:, 3])
    assert np.allclose(yaw, np.linspace(0, np.pi / 2, 5))


# ------------------------------------------------------------------- npz


def test_npz_roundtrip_is_exact(tmp_path):
    qpos = smooth_qpos(45, 30.0)
    contact = np.zeros(45, bool)
    contact[10:30] = True
    layout = [GroundTruthObject("chair", 0.45, 0.1, 0.9, -1.2, (0.5, 0.48, 0.45))]
    motion = motion_from_qpos("roundtrip", 30.0, qpos, contact=contact, layout=layout, contact_gt=contact)
    path = tmp_path / "m.npz"
    save_npz(motion, path)
    back = load_motion(path)
    for key in ("qpos", "qvel", "body_pos", "contact"):
        assert np.array_equal(getattr(back, key), getattr(motion, key)), key
    assert back.fps == motion.fps and back.name == "roundtrip" and back.body_names == sk.BODY_NAMES
    assert back.layout == layout and np.array_equal(back.contact_gt, contact)
    # a different rate resamples instead
    half = load_npz(path, fps=15.0)
    assert half.num_frames == 23 and np.allclose(half.qpos[:, 7:], qpos[::2, 7:])


def test_time_crop_bounds(tmp_path):
    motion = motion_from_qpos("c", 30.0, smooth_qpos(90, 30.0))
    cropped = crop_time(motion, 0.5, 2.0)
    assert cropped.num_frames == 46 and np.array_equal(cropped.qpos[0], motion.qpos[15])
    for start, end in ((-1.0, None), (None, 5.0), (2.0, 1.0)):
        with pytest.raises(InferactError):
            crop_time(motion, start, end)


# -------------------------------------------------------- real clips (shared data)


@pytest.fixture(scope="module")
def real_clips(shared_data):
    clips = {}
    for path in sorted((shared_data / "motions").glob("*.npy")):
        clips[path.stem] = (path, *load_motion_report(path, fps=30.0))
    assert clips, "no .npy clips in shared data"
    return clips


def test_export_reproduces_file_forward_kinematics(real_clips, tmp_path):
    """Acceptance: for every clip, exported body_pos == the file's own FK at the export times, ground-corrected
    (``ranges="exact"``). With the default in-range fit, the clips whose hips leave their ranges (chair_mo,
    lie_down, lie_down_2) stay within 1 cm of it on average and 25 cm at worst: chair_mo sits with its
    thighs spread 20 deg past the hip abduction limit, which no in-range pose reaches (20 cm at a foot)."""
    for name, (path, fitted, fitted_report) in real_clips.items():
        motion, report = load_motion_report(path, fps=30.0, ranges="exact")
        out = tmp_path / f"{name}.npz"
        save_npz(motion, out)
        with np.load(out) as data:
            assert set(data.files) >= {"fps", "qpos", "qvel", "body_names", "body_pos", "contact"}
            body_pos, fps = data["body_pos"], float(data["fps"])
            assert data["qpos"].shape == (len(body_pos), 35) and data["qvel"].shape == (len(body_pos), 34)
            assert tuple(data["body_names"]) == sk.BODY_NAMES
        raw = np.load(path, allow_pickle=True).item()
        src_fps = float(raw["fps"])
        local = raw["rotation"]["arr"].astype(np.float64)
        root = raw["root_translation"]["arr"].astype(np.float64)
        offsets = raw["skeleton_tree"]["local_translation"]["arr"].astype(np.float64)
        idx = np.round(np.arange(len(body_pos)) / fps * src_fps).astype(int)
        assert np.allclose(idx, np.arange(len(body_pos)) / fps * src_fps)  # 60->30 and 30->30: exact frames
        P, G = numpy_fk(local[idx], root[idx], offsets)
        P[..., 2] -= numpy_lowest_foot(P, G)
        err = np.linalg.norm(P - body_pos, axis=-1)
        assert err.mean() < 0.01 and err.max() < 0.03, (name, err.mean(), err.max())
        fit_err = np.linalg.norm(P - fitted.body_pos + [0, 0, fitted_report.ground_offset - report.ground_offset], axis=-1)
        assert fit_err.mean() < 0.01 and fit_err.max() < 0.25, (name, fit_err.mean(), fit_err.max())
        assert fitted_report.clipped == (report.out_of_range_frames > 0)
        assert np.isclose(report.ground_offset, -numpy_lowest_foot(*numpy_fk(local[idx], root[idx], offsets)), atol=1e-4)


def test_real_clip_windows(real_clips):
    kinds = {name: [w.kind for w in report.windows] for name, (_, _, report) in real_clips.items()}
    for name in ("armchair", "chair_mo"):
        assert kinds[name] == ["sit"], (name, kinds[name])
    for name in ("lie_down", "lie_down_2"):
        assert kinds[name] == ["lie"], (name, kinds[name])
    for name in ("jump_over_obstacle", "two_feet_jump", "walk"):
        assert kinds[name] == ["none"], (name, kinds[name])
    w = real_clips["chair_mo"][2].windows[0]
    assert 10.5 <= w.start_s <= 13.6 and 29.0 <= w.end_s <= 32.0  # seated ~13.6-29 s plus margins
    _, armchair, _ = real_clips["armchair"]
    seated = crop_time(armchair, 14.0, 19.0).body_pos[:, 0]
    assert np.allclose(seated[:, :2].mean(0), [0.0, 0.87], atol=0.1)


def test_auto_crop_keeps_the_window(real_clips):
    path, full, report = real_clips["lie_down"]
    cropped, rep = load_motion_report(path, crop="auto")
    w = report.windows[0]
    assert rep.crop == (w.start_s, w.end_s)
    assert abs(cropped.duration - (w.end_s - w.start_s)) <= 1.0 / 30 + 1e-9
    first = int(np.ceil(w.start_s * 30 - 1e-3))
    assert np.array_equal(cropped.qpos[0], full.qpos[first])
    assert [x.kind for x in interaction_windows(cropped)] == ["lie"]


def test_auto_crops_start_and_end_upright(real_clips):
    """A margin that lands mid-descent (lie_down lies down slowly) moves back to an upright frame, so
    reference-state initialisation and the frame-0 evaluation never start the character falling."""
    from inferact.motion.crop import upright_frames

    for name in ("armchair", "chair_mo", "lie_down", "lie_down_2"):
        path, full, report = real_clips[name]
        cropped, rep = load_motion_report(path, crop="auto")
        first = int(np.ceil(rep.crop[0] * full.fps - 1e-3))
        last = first + cropped.num_frames - 1
        upright = upright_frames(full)  # labelled on the full clip: smoothing at a crop's edge sees less
        assert upright[first] and upright[last], (name, first, last)
    # lie_down: the 2 s margin alone starts at 7.47 s, pelvis 0.76 m and falling; the crop starts earlier
    assert real_clips["lie_down"][2].windows[0].start_s < 7.0


def test_window_edges_move_to_the_nearest_upright_frames():
    from inferact.motion.crop import _extend_to_upright

    upright = np.array([1, 1, 0, 0, 0, 0, 0, 1, 0, 1], bool)
    assert _extend_to_upright(upright, 4, 6) == (1, 7)
    assert _extend_to_upright(upright, 1, 7) == (1, 7)  # already upright: unchanged
    assert _extend_to_upright(np.zeros(10, bool), 4, 6) == (4, 6)  # none on either side: unchanged
