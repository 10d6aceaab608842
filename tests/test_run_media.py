"""Run media from a constructed (untrained) trajectory: the .rrd verifies, the mp4s decode with the expected frame count,
the layout-run plots are written; the trajectory file round-trips."""

import json

import numpy as np
import pytest

from inferact.viz.trajectory import Trajectory
from inferact.motion.procedural import synthesize
from inferact.scene.catalogue import builtin_objects
from inferact.scene.types import Layout, Placement, Slot
from inferact.viz.plots import plot_contact_values, plot_object_probabilities
from inferact.viz.run_media import read_pseudo_labels, write_comparison_video, write_run_recording, write_run_video
from readers import probe_video
from inferact.harness.suites import TABLE1_METHODS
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


def _frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    w, h = next(reader)["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def _colourful(panel) -> float:
    """Fraction of pixels with colour (the greyed panel of an ended episode has none)."""
    p = panel.astype(int)
    return float(((p.max(axis=2) - p.min(axis=2)) > 30).mean())


def _fell(traj, n):
    """The first ``n`` rows of ``traj`` as a rollout that fell at its last step."""
    terms = {"reward": np.ones(n - 1), "terminated": np.r_[np.zeros(n - 2), 1.0], "fell": np.r_[np.zeros(n - 2), 1.0]}
    return Trajectory(traj.motion, traj.fps, traj.qpos[:n], traj.ref_qpos[:n], terms, traj.layout)


def test_run_and_comparison_videos_decode(tmp_path, traj):
    from inferact.viz.run_media import Panel

    assert write_run_video(tmp_path / "video.mp4", traj, width=160, height=128, label="sim") == T
    info = probe_video(tmp_path / "video.mp4")
    assert (info["codec"], info["frames"], info["width"], info["height"]) == ("h264", T, 160, 128)
    table = {o.name: o for o in builtin_objects()}
    short = traj.qpos[: T // 2]
    n = write_comparison_video(tmp_path / "comparison.mp4", [Panel("reference", traj.ref_qpos, traj.layout),
                                                             Panel("SUMMON", short, None, "fell"),
                                                             Panel("Ours", traj.qpos, traj.layout)], table, 30.0, 160, 128,
                               title=("sit", "Table 1"))
    info = probe_video(tmp_path / "comparison.mp4")
    # a 2 x 2 grid (one place empty) under the title bar, which makes the height a multiple of 16 itself
    assert n == T and info["frames"] == T and info["width"] == 2 * 160
    assert info["height"] > 2 * 128 and info["height"] % 16 == 0


def test_comparison_greys_and_marks_an_ended_episode(tmp_path, traj):
    """Issue 29: the comparison held a fallen rollout's last frame with no mark, so it looked like a statue."""
    from inferact.viz.render import END_BAR_RGB
    from inferact.viz.run_media import Panel

    table = {o.name: o for o in builtin_objects()}
    w, h = 160, 128
    write_comparison_video(tmp_path / "c.mp4", [Panel("reference", traj.ref_qpos, traj.layout),
                                                Panel("fell", traj.qpos[:4], traj.layout, "fell")], table, 30.0, w, h)
    frames = _frames(tmp_path / "c.mp4")
    early, late = frames[2], frames[-1]
    assert _colourful(late[:, :w]) > 0.05  # the reference goes on in colour
    assert _colourful(early[:, w:]) > 0.05 and _colourful(late[60:h - 40, w:]) < 0.01  # the ended panel is greyed...
    mark = late[h - 10:h, w:].reshape(-1, 3).astype(int)
    assert np.abs(np.median(mark, axis=0) - END_BAR_RGB).max() < 60  # ...with its red end bar at the bottom


def test_run_video_ends_on_a_marked_hold_when_the_episode_fell(tmp_path, traj):
    from inferact.viz.run_media import END_HOLD_S, end_mark, episode_end

    fell = _fell(traj, 6)
    assert episode_end(fell) == "fell" and episode_end(traj) is None and end_mark("fell", 5) == "fell after frame 5"
    drifted = Trajectory(fell.motion, fell.fps, fell.qpos, fell.ref_qpos, {**fell.terms, "fell": np.zeros(5)}, fell.layout)
    assert episode_end(drifted) == "drifted"
    n = write_run_video(tmp_path / "v.mp4", fell, width=160, height=128, label="Ours: sit")
    assert n == 6 + int(END_HOLD_S * 30)
    frames = _frames(tmp_path / "v.mp4")
    assert _colourful(frames[0][40:85]) > 0.05 and _colourful(frames[-1][40:85]) < 0.01  # between the bars


def test_comparisons_show_every_table1_method_under_its_table_name(tmp_path, traj, monkeypatch):
    """Issue 29: 'Ours w/ POSA' was missing from comparison.mp4 and 'Ours' was called INFERACT; the title now says
    the motion, preset and commit."""
    import json

    from inferact.harness import suite_cli
    from inferact.harness.suites import expand_suite

    cells = expand_suite("table1", "smoke", root=tmp_path, program=("inferact",))
    by = {c.method.name: c for c in cells}
    for name in ("summon_physics", "inferact"):  # Ours w/ POSA has no rollout: its panel says so
        by[name].run_dir.mkdir(parents=True)
        _fell(traj, 5).save(by[name].run_dir / "trajectory.npz")
        (by[name].run_dir / "meta.json").write_text(json.dumps({"segments": [{"commit": "abcdef0123", "dirty": False}]}))
    seen = {}

    def fake_video(path, panels, objects, fps, width, height, title=()):
        seen.update(panels=panels, title=title)
        return 1

    monkeypatch.setattr("inferact.viz.run_media.write_comparison_video", fake_video)
    suite_cli.write_comparisons(cells, tmp_path, "table1", 64, 48, None, preset="smoke")
    labels = [p.label for p in seen["panels"]]
    assert labels == ["reference"] + [m.label for m in TABLE1_METHODS if m.physics]
    assert labels[1:] == ["SUMMON in physics", "Ours w/ POSA", "Ours"]
    posa = seen["panels"][2]
    assert posa.qpos is None and "no rollout" in posa.ended and seen["panels"][3].ended == "fell"
    title = " ".join(seen["title"])
    assert "sit_h0.45_s0" in title and "preset smoke" in title and "commit abcdef0" in title


def test_run_video_is_labelled_with_the_method(tmp_path):
    """Issue 29: a run's video was labelled with the motion name only."""
    import json

    from inferact.harness.suite_cli import method_label
    from inferact.harness.suites import expand_suite

    cell = [c for c in expand_suite("table1", "smoke", root=tmp_path, program=("inferact",)) if c.method.name == "inferact_posa"][0]
    cell.run_dir.mkdir(parents=True)
    (cell.run_dir / "cell.json").write_text(json.dumps(cell.identity()))
    assert method_label(cell.run_dir) == "Ours w/ POSA"
    (tmp_path / "t").mkdir()
    assert method_label(tmp_path / "t") == "tracker"


def test_layout_run_plots(tmp_path, traj):
    labels = read_pseudo_labels(_pseudo_csv(tmp_path / "p.csv", traj.motion, 40))
    for path in (plot_object_probabilities(_generator(traj.motion), tmp_path / "probs.png"),
                 plot_contact_values({traj.motion: labels}, tmp_path / "values.png")):
        assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
