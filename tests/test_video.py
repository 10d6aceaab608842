"""H.264 writing/probing and off-screen rendering of a short motion."""

import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot
from inferact.viz.render import CameraConfig, draw_label, render_motion_frames, side_by_side
from inferact.viz.video import probe_video, write_h264


def _gradient_frames(n, w, h):
    x = np.linspace(0, 255, w, dtype=np.float64)[None, :, None]
    return [np.broadcast_to((x + 8 * t) % 256, (h, w, 3)).astype(np.uint8) for t in range(n)]


def _standing_qpos(T=6):
    q = np.zeros((T, 35))
    q[:, 3] = 1.0
    q[:, 2] = 0.89
    q[:, 0] = np.linspace(-0.3, 0.3, T)
    return q


CRATE = ObjectSpec("crate", "other", (Box((0, 0, 0.25), (0.3, 0.3, 0.25)),), 0.5)


def test_h264_round_trip(tmp_path):
    path = tmp_path / "v.mp4"
    assert write_h264(path, iter(_gradient_frames(12, 64, 48)), fps=24) == 12
    info = probe_video(path)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert (info["width"], info["height"], info["frames"]) == (64, 48, 12)
    assert info["fps"] == pytest.approx(24)


def test_h264_pads_odd_sizes_to_macro_blocks(tmp_path):
    path = tmp_path / "odd.mp4"
    write_h264(path, _gradient_frames(3, 50, 30), fps=10)
    info = probe_video(path)
    assert (info["width"], info["height"], info["frames"]) == (64, 32, 3)


def test_h264_rejects_bad_input(tmp_path):
    with pytest.raises(InferactError, match="no frames"):
        write_h264(tmp_path / "empty.mp4", [], fps=30)
    with pytest.raises(InferactError, match="size"):
        write_h264(tmp_path / "mixed.mp4", _gradient_frames(1, 64, 48) + _gradient_frames(1, 32, 48), fps=30)
    with pytest.raises(InferactError, match="fps"):
        write_h264(tmp_path / "fps.mp4", _gradient_frames(1, 64, 48), fps=0)
    with pytest.raises(InferactError, match="does not exist"):
        probe_video(tmp_path / "missing.mp4")


def test_render_shows_character_and_object():
    layout = Layout((Slot("crate", Placement(0.0, 1.2, 0.0)),))
    frames = list(render_motion_frames(_standing_qpos(), layout, [CRATE], width=96, height=64, shadows=False, antialias=False))
    assert len(frames) == 6 and frames[0].shape == (64, 96, 3) and frames[0].dtype == np.uint8
    f = frames[0].astype(int)
    blue_object = (f[..., 2] > f[..., 0] + 40).sum()  # the crate's slot colour is blue-grey, floor and sky are not
    orange_body = (f[..., 0] > f[..., 2] + 60).sum()  # the humanoid is orange-brown
    assert blue_object > 20 and orange_body > 20
    # the root moves 0.6 m: the frames must differ
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5
    tracked = list(render_motion_frames(_standing_qpos(), None, None, 64, 48, CameraConfig(mode="track"), frame_indices=[0, 5]))
    assert len(tracked) == 2


def test_render_validates_before_gl():
    with pytest.raises(InferactError, match="multiples of 16"):
        next(render_motion_frames(_standing_qpos(), width=100, height=64))
    with pytest.raises(InferactError, match="qpos"):
        next(render_motion_frames(np.zeros((4, 30))))
    bad = _standing_qpos()
    bad[2, 9] = np.nan
    with pytest.raises(InferactError, match="NaN"):
        next(render_motion_frames(bad, width=64, height=48))
    with pytest.raises(InferactError, match="camera"):
        next(render_motion_frames(_standing_qpos(), camera=CameraConfig(mode="orbit"), width=64, height=48))
    with pytest.raises(InferactError, match="not among|catalogue|unknown|crate2"):
        next(render_motion_frames(_standing_qpos(), Layout((Slot("crate2", Placement(0, 0, 0)),)), [CRATE], 64, 48))


def test_side_by_side_and_labels():
    a = [np.zeros((32, 48, 3), np.uint8)] * 3
    b = [np.full((32, 16, 3), 100, np.uint8)]
    out = side_by_side([a, b], ["ref", "sim"])
    assert len(out) == 3 and out[0].shape == (32, 64, 3)
    assert (out[2][:, 48:] == out[0][:, 48:]).all()  # the short panel holds its last frame
    assert out[0][:, :48].max() > 0  # the label was drawn into the black panel
    assert a[0].max() == 0  # inputs are not modified
    labelled = draw_label(np.zeros((48, 64, 3), np.uint8), "x")
    assert labelled.max() > 100 and labelled[:24, :32].max() > 100  # white text, top-left
    with pytest.raises(InferactError, match="height"):
        side_by_side([a, [np.zeros((16, 16, 3), np.uint8)]])


def test_labels_sit_on_a_dark_title_bar_readable_on_the_light_sky():
    sky = np.full((240, 320, 3), 235, np.uint8)
    out = draw_label(sky, "INFERACT w/ POSA")
    bar = out[:14]
    assert np.median(bar) < 90 and bar.max() > 200  # dark band, white text on it
    assert (out[40:] == 235).all()  # the picture below the bar is untouched


def test_default_camera_is_a_three_quarter_front_view_of_the_motion():
    from inferact.motion.procedural import synthesize
    from inferact.viz.render import facing_heading, front_azimuth

    q = np.zeros((5, 35))
    q[:, 2], q[:, 3], q[:, 6] = 0.9, np.cos(np.pi / 4), np.sin(np.pi / 4)  # yawed +90 deg: facing +y
    assert facing_heading(q) == pytest.approx(np.pi / 2)
    assert front_azimuth(q) == pytest.approx(90 + 180 + 35)  # camera looks back along -y, 35 deg to the side
    motion = synthesize("sit", 0.45)
    seated = int(np.argmin(motion.qpos[:, 2]))
    w, z = motion.qpos[seated, 3], motion.qpos[seated, 6]
    facing = np.array([1 - 2 * z * z, 2 * w * z])  # the seated pelvis' forward axis (little roll/pitch)
    az = np.radians(front_azimuth(motion.qpos))
    camera_side = -np.array([np.cos(az), np.sin(az)])  # where the camera stands, seen from what it looks at
    assert camera_side @ facing / np.linalg.norm(facing) > np.cos(np.radians(45))  # in front of the sitter
    assert CameraConfig().azimuth is None
