"""`make demo` / `inferact preview`: a playable H.264 video with the expected frame count and a valid .rrd."""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.runs.run_dir import run_path
from inferact.motion.derive import motion_from_qpos
from inferact.motion.motion import GroundTruthObject
from inferact.scene.types import Box, ObjectSpec
from inferact.viz import cli as viz_cli
from inferact.viz.preview import PreviewConfig, layout_from_ground_truth, run_demo, video_frame_indices
from readers import probe_video

RERUN = Path(sys.executable).with_name("rerun")
if not RERUN.exists():  # an interpreter outside the venv: use the rerun on PATH
    RERUN = Path(shutil.which("rerun") or "rerun")
SMALL = PreviewConfig(width=96, height=64, shadows=False, antialias=False)


def _sit_like_motion(fps=30.0, seconds=2.0):
    """A short motion with a ground-truth seat: the pelvis lowers from standing towards 0.5 m and back."""
    T = int(round(seconds * fps)) + 1
    q = np.zeros((T, sk.QPOS_DIM))
    q[:, 3] = 1.0
    s = np.sin(np.linspace(0, np.pi, T))
    q[:, 2] = 0.89 - 0.35 * s
    q[:, 7 + sk.DOF_NAMES.index("right_knee")] = 1.2 * s
    q[:, 7 + sk.DOF_NAMES.index("left_knee")] = 1.2 * s
    contact = s > 0.9
    seat = GroundTruthObject("chair", 0.45, 0.0, -0.3, 0.0, (0.5, 0.5, 0.45))
    return motion_from_qpos("demo_test", fps, q, contact=contact, layout=[seat], contact_gt=contact)


def _verify(path):
    return subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)


def test_demo_writes_h264_video_and_valid_recording(tmp_path):
    motion = _sit_like_motion()
    result = run_demo(tmp_path / "run", SMALL, motion=motion, argv=["inferact", "demo"], progress=False)
    info = probe_video(result.video)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert (info["width"], info["height"]) == (96, 64)
    assert info["frames"] == motion.num_frames == result.frames
    assert info["fps"] == pytest.approx(30.0)
    check = _verify(result.recording)
    assert check.returncode == 0, check.stderr
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["status"] == "finished" and meta["end_time"] and meta["argv"] == ["inferact", "demo"]
    assert [s["status"] for s in meta["segments"]] == ["finished"]
    assert set(meta["packages"]) >= {"jax", "mujoco", "mujoco-mjx", "flax", "optax", "rerun-sdk"}
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["motion"]["frames"] == motion.num_frames and config["preview"]["width"] == 96
    assert len(config["layout"]) == 1


def test_demo_video_has_a_title(tmp_path):
    """Issue 29: the demo video had no label or title; it now names the motion and says it is a kinematic preview."""
    import imageio_ffmpeg

    from inferact.viz.preview import preview_title

    motion = _sit_like_motion(seconds=0.3)
    config = PreviewConfig(width=320, height=240, shadows=False, antialias=False, embed_video=False)
    result = run_demo(tmp_path / "run", config, motion=motion, progress=False)
    reader = imageio_ffmpeg.read_frames(str(result.video))
    next(reader)
    frame = np.frombuffer(next(reader), np.uint8).reshape(240, 320, 3)
    bar = frame[:30]
    assert np.median(bar) < 90 and (bar.min(axis=2) > 200).any(axis=1).sum() >= 15  # dark bar, white text on it
    assert preview_title(motion) == "demo_test: kinematic preview"


def test_60fps_motion_gives_30fps_video(tmp_path):
    motion = _sit_like_motion(fps=60.0, seconds=1.0)
    result = run_demo(tmp_path / "run60", SMALL, motion=motion, progress=False)
    info = probe_video(result.video)
    assert info["frames"] == len(range(0, motion.num_frames, 2)) == result.frames
    assert info["fps"] == pytest.approx(30.0)
    assert _verify(result.recording).returncode == 0
    idx, fps = video_frame_indices(61, 24.0, 30.0)  # slower than the target: every frame, at the motion's rate
    assert len(idx) == 61 and fps == 24.0


def test_layout_from_ground_truth_picks_closest_seat_or_falls_back():
    motion = _sit_like_motion()
    seat = lambda name, h, cat="chair": ObjectSpec(name, cat, (Box((0, 0, h / 2), (0.25, 0.25, h / 2)),), h)  # noqa: E731
    layout, table = layout_from_ground_truth(motion, [seat("low", 0.40), seat("mid", 0.46), seat("stool", 0.45, "stool")])
    assert [s.object for s in layout.slots] == ["mid"] and set(table) == {"mid"}
    assert (layout.slots[0].placement.x, layout.slots[0].placement.y) == (0.0, -0.3)
    layout, table = layout_from_ground_truth(motion, [seat("high", 0.75)])  # too far from 0.45 m
    (name,) = table
    assert table[name].source == "ground_truth" and table[name].support_height == pytest.approx(0.45)
    lo, hi = table[name].bounds
    assert np.allclose(hi - lo, (0.5, 0.5, 0.45))


def test_run_path_and_cli_errors(tmp_path):
    assert run_path("demo", "preview", "sit_h0.45_s0", 0) == Path("runs/demo/preview/sit_h0.45_s0/s0")
    with pytest.raises(InferactError, match="run folder"):
        run_path("demo", "preview", "../escape", 0)
    parser = argparse.ArgumentParser()
    viz_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["demo", "--width", "100", "--out", str(tmp_path / "x")])
    with pytest.raises(InferactError, match="multiples of 16"):
        args.func(args)
    args = parser.parse_args(["preview", "--motion", str(tmp_path / "missing.npz")])
    with pytest.raises(InferactError, match="does not exist"):
        args.func(args)
    assert not (tmp_path / "x").exists()  # nothing written before validation


def test_preview_cli_on_saved_motion(tmp_path):
    pytest.importorskip("inferact.motion.load")
    from inferact.motion.motion import save_npz

    motion = _sit_like_motion()
    save_npz(motion, tmp_path / "m.npz")
    parser = argparse.ArgumentParser()
    viz_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["preview", "--motion", str(tmp_path / "m.npz"), "--out", str(tmp_path / "p"),
                              "--width", "64", "--height", "48", "--quiet", "--fast"])
    assert args.func(args) == 0
    assert probe_video(tmp_path / "p" / "video.mp4")["frames"] == motion.num_frames
    assert _verify(tmp_path / "p" / "recording.rrd").returncode == 0


def test_builtin_demo_motion(tmp_path):
    pytest.importorskip("inferact.motion.procedural")
    config = PreviewConfig(width=64, height=48, video_fps=10.0, shadows=False, antialias=False)  # every 3rd frame: fast
    result = run_demo(tmp_path / "builtin", config, progress=False)
    assert probe_video(result.video)["frames"] == result.frames > 20
    assert _verify(result.recording).returncode == 0
