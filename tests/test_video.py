"""H.264 writing/probing and off-screen rendering of a short motion; labels, grids, the fixed camera's framing."""

import warnings

import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot
from inferact.viz.render import CameraConfig, draw_label, render_motion_frames
from inferact.viz.video import write_h264
from readers import probe_video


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


def test_grid_and_labels():
    from inferact.viz.render import greyed, grid

    a = np.zeros((32, 48, 3), np.uint8)
    b = np.full((32, 48, 3), 100, np.uint8)
    out = grid([a, b, a], cols=2)
    assert out.shape == (64, 96, 3)
    assert (out[:32, 48:] == 100).all() and (out[32:, 48:] == 30).all()  # the empty place is dark, not a panel
    labelled = draw_label(np.zeros((48, 64, 3), np.uint8), "x")
    assert labelled.max() > 100 and labelled[:24, :32].max() > 100  # white text, top-left
    assert a.max() == 0  # inputs are not modified
    with pytest.raises(InferactError, match="must all be"):
        grid([a, np.zeros((16, 16, 3), np.uint8)], cols=2)
    grey = greyed(np.dstack([np.full((4, 4), 200), np.zeros((4, 4)), np.zeros((4, 4))]).astype(np.uint8))
    assert (grey[..., 0] == grey[..., 1]).all() and (grey[..., 1] == grey[..., 2]).all()  # no colour left


LABEL_MIN_PX = 20  # issue 29: labels were about 8 px tall in a 240-pixel panel; 20 px capitals read at 1080p


def _bar_rows(frame) -> int:
    """Height of the dark title bar across the top of a frame drawn on a light background (rows with its dark ground)."""
    light = frame.min(axis=(1, 2)) >= 150
    return int(np.argmax(light)) if light.any() else len(frame)


def _text_rows(frame, rows):
    """How many pixel rows of ``frame[rows]`` hold white text."""
    return int((frame[rows].min(axis=2) > 200).any(axis=1).sum())


def test_labels_sit_on_a_dark_title_bar_readable_on_the_light_sky():
    sky = np.full((240, 320, 3), 235, np.uint8)
    out = draw_label(sky, "Ours w/ POSA")
    bar = _bar_rows(out)
    assert 0 < bar < 60 and out[:bar].max() > 200  # dark band, white text on it
    assert (out[bar:] == 235).all()  # the picture below the bar is untouched
    assert _text_rows(out, slice(0, bar)) >= LABEL_MIN_PX
    long = draw_label(sky, "a label far too long to fit across a panel of three hundred and twenty pixels")
    assert _text_rows(long, slice(0, _bar_rows(long))) >= LABEL_MIN_PX  # cut with '..', not shrunk


def test_labels_of_several_lines_and_at_the_bottom():
    from inferact.viz.render import label_bar_height

    sky = np.full((240, 320, 3), 235, np.uint8)
    two = draw_label(sky, ["sit_h0.45_s0", "Table 1, preset smoke"])
    assert _bar_rows(two) == label_bar_height(240, 2) and _text_rows(two, slice(0, _bar_rows(two))) >= 2 * LABEL_MIN_PX
    low = draw_label(sky, "fell after frame 9", bottom=True)
    bar = label_bar_height(240)
    assert (low[:240 - bar] == 235).all() and np.median(low[240 - bar:]) < 90


def test_a_long_title_wraps_instead_of_being_cut():
    import cv2

    from inferact.viz.render import _FONT, _label_metrics, wrap_lines

    title = "Table 1, preset smoke, seed 0, commits 005ed77+dirty, 9e355d3"
    lines = wrap_lines(["sit_h0.45_s0", title], 320, 20)
    assert lines[0] == "sit_h0.45_s0" and len(lines) >= 3 and " ".join(lines[1:]) == title
    scale, thick, *_ = _label_metrics(20)
    assert all(cv2.getTextSize(line, _FONT, scale, thick)[0][0] <= 320 for line in lines)


def test_fixed_camera_centres_the_character_below_the_title_and_fills_the_frame():
    """Issue 29: the demo's figure was small and low, the top third empty (a bounding sphere of the root path and a
    standing height, seen from above: 77 % of the frame's height, below its centre)."""
    from inferact.scene.ground_truth import layout_from_ground_truth
    from inferact.viz.preview import demo_motion
    from inferact.viz.render import label_bar_height

    motion = demo_motion()
    layout, table = layout_from_ground_truth(motion)
    w, h = 320, 240
    frames = list(render_motion_frames(motion.qpos[::40], layout, table, w, h, shadows=False, antialias=False, label="sit"))
    top = label_bar_height(h)
    rows = [np.nonzero((f.astype(int)[..., 0] > f.astype(int)[..., 2] + 60).any(axis=1))[0] for f in frames]  # orange body
    lo, hi = min(r.min() for r in rows), max(r.max() for r in rows)
    free = h - top
    assert lo > top and hi < h - 1  # whole, and nothing under the title bar
    assert (hi - lo) / free > 0.86  # the motion's extent fills the frame below the bar
    assert abs((lo + hi) / 2 - (top + h) / 2) < 0.05 * free  # and is centred in it


def test_h264_after_jax_has_started_gives_no_fork_warning(tmp_path):
    """Issue 29: media.log carried JAX's os.fork() deadlock warning (imageio-ffmpeg's preexec_fn runs Python's
    fork hooks); ffmpeg now starts in a new session without them."""
    import jax
    import jax.numpy as jnp

    jax.block_until_ready(jax.jit(lambda x: x + 1)(jnp.ones(3)))  # JAX's threads are up, as in `suite media`
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert write_h264(tmp_path / "v.mp4", _gradient_frames(3, 32, 32), fps=10) == 3
    assert not [w for w in caught if "fork" in str(w.message)]
    assert probe_video(tmp_path / "v.mp4")["frames"] == 3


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
