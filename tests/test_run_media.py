"""Run media from a constructed (untrained) trajectory: the .rrd verifies, the mp4s decode with the expected frame count,
the layout-run plots are written; the trajectory file round-trips."""

import json

import numpy as np
import pytest

from inferact.eval.trajectory import Trajectory
from inferact.motion.procedural import synthesize
from inferact.scene.catalogue import builtin_objects
from inferact.scene.types import Layout, Placement, Slot
from inferact.viz.plots import plot_contact_values, plot_object_probabilities
from inferact.viz.run_media import read_pseudo_labels, write_comparison_video, write_run_recording, write_run_video
from inferact.viz.video import probe_video
from tests.test_recording import rrd_rows, rrd_verify

T = 12  # rows of the constructed rollout


@pytest.fixture(scope="module")
def traj():
    motion = synthesize("sit", 0.45)
    ref = motion.qpos[:T]
    sim = ref.copy()
    sim[:, 0] += 0.05  # the "simulated" character drifts a little from its reference
    gt = motion.layout[0]
    layout = Layout((Slot("chair_dining", Placement(gt.x, gt.y, gt.yaw)),))
    terms = {"reward": np.linspace(0.2, 0.8, T - 1), "r_root_pos": np.full(T - 1, 0.5), "contact": (np.arange(T - 1) > 6).astype(float),
             "max_body_error": np.full(T - 1, 0.05)}
    return Trajectory(motion.name, 30.0, sim, ref, terms, layout)


def _pseudo_csv(path, motion, n):
    rows = ["motion,frame,v_contact,v_free,label,kinematic_label"]
    for f in range(n):
        v1, v0 = 0.5 + 0.1 * np.sin(f / 3), 0.5
        rows.append(f"{motion},{f},{v1:.5f},{v0:.5f},{int(v1 > v0)},{int(f > n // 2)}")
    path.write_text("\n".join(rows) + "\n")
    return path


def _generator(motion):
    objs = [{"object": o.name, "category": o.category, "support_height": o.support_height, "probability": p, "placement_mean": [0, 0, 0]}
            for o, p in zip(builtin_objects()[:4], (0.6, 0.25, 0.1, 0.05))]
    return {"iteration": 6, "motions": [{"motion": motion, "slots": [{"slot": 0, "active": True, "objects": objs},
                                                                     {"slot": 1, "active": False, "objects": objs}]}]}


def test_trajectory_round_trip(tmp_path, traj):
    back = Trajectory.load(traj.save(tmp_path / "t.npz"))
    assert back.motion == traj.motion and back.fps == 30.0 and back.layout == traj.layout
    np.testing.assert_allclose(back.qpos, traj.qpos)
    assert set(back.terms) == set(traj.terms) and len(back.terms["reward"]) == T - 1


def test_run_recording_verifies_with_every_entity(tmp_path, traj):
    labels = read_pseudo_labels(_pseudo_csv(tmp_path / "p.csv", traj.motion, T))
    training = {"tracking_score": (np.array([2, 4, 6]), np.array([0.3, 0.4, 0.5]))}
    path = write_run_recording(tmp_path / "recording.rrd", traj, pseudo_labels=labels, training=training,
                               generator_slot=_generator(traj.motion)["motions"][0]["slots"][0])
    result = rrd_verify(path)
    assert result.returncode == 0, result.stderr
    rows = rrd_rows(path)
    for entity in ("geoms/spheres", "geoms/capsules", "geoms/boxes"):
        assert rows[f"/world/sim/{entity}"] == T and rows[f"/world/reference/{entity}"] == T
    assert rows["/world/reference/skeleton"] == T and "/world/sim/skeleton" not in rows
    assert rows["/series/reward/reward"] == T - 1 and rows["/series/contact/simulated"] == T - 1
    assert rows["/series/contact/pseudo_label"] == T and rows["/series/frame_value/V_contact"] == T
    assert rows["/training/tracking_score"] == 3
    assert "/generator/probabilities" in rows and "/world/objects/slot0_chair_dining" in rows


def test_run_and_comparison_videos_decode(tmp_path, traj):
    assert write_run_video(tmp_path / "video.mp4", traj, width=160, height=128, label="sim") == T
    info = probe_video(tmp_path / "video.mp4")
    assert (info["codec"], info["frames"], info["width"], info["height"]) == ("h264", T, 160, 128)
    table = {o.name: o for o in builtin_objects()}
    short = traj.qpos[: T // 2]  # a rollout that fell holds its last frame
    n = write_comparison_video(tmp_path / "comparison.mp4", [("reference", traj.ref_qpos, traj.layout), ("SUMMON", short, None),
                                                             ("INFERACT", traj.qpos, traj.layout)], table, 30.0, 160, 128)
    info = probe_video(tmp_path / "comparison.mp4")
    assert n == T and info["frames"] == T and info["width"] == 3 * 160 and info["height"] == 128


def test_layout_run_plots(tmp_path, traj):
    labels = read_pseudo_labels(_pseudo_csv(tmp_path / "p.csv", traj.motion, 40))
    for path in (plot_object_probabilities(_generator(traj.motion), tmp_path / "probs.png"),
                 plot_contact_values({traj.motion: labels}, tmp_path / "values.png")):
        assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
