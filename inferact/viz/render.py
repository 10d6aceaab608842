"""Off-screen MuJoCo rendering of a kinematic motion (qpos per frame) among static furniture.

Frames come from ``mujoco.Renderer`` on an EGL context (headless). The camera
is either fixed, framing the whole root trajectory and every object, or
tracking the pelvis at a fixed distance. Labels drawn into the frames and
:func:`side_by_side` prepare comparison videos (reference vs. simulation,
method A vs. B).
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from typing import Iterable, Iterator, Mapping, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first mujoco import (see inferact/viz/__init__.py)
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from inferact.character import skeleton as sk  # noqa: E402
from inferact.character.mjcf import PhysicsOptions, world_xml  # noqa: E402
from inferact.errors import InferactError  # noqa: E402
from inferact.scene.placement import box_world_poses, static_object_xml  # noqa: E402
from inferact.scene.types import Layout, ObjectSpec  # noqa: E402

# distinct, muted colours for object slots 0, 1, 2, ...
SLOT_RGBA = ("0.45 0.55 0.75 1", "0.75 0.55 0.40 1", "0.50 0.70 0.50 1", "0.70 0.50 0.70 1")
SKYBOX_XML = '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.7 0.85" rgb2="0.95 0.95 0.97" width="256" height="256"/>'
CHARACTER_HEIGHT = 1.75  # vertical extent the fixed camera keeps in view above each root position (m)


@dataclass(frozen=True)
class CameraConfig:
    """How the render camera is placed (MuJoCo free-camera parameters)."""

    mode: str = "fixed"
    """"fixed": one camera framing the whole root trajectory and all objects; "track": follows the pelvis."""
    azimuth: float | None = None
    """Horizontal viewing direction in degrees (MuJoCo: the camera looks along (cos az, sin az); -90 looks along -y,
    i.e. at the front of a character facing +y). None: a three-quarter front view of the motion, see
    :func:`front_azimuth`."""
    three_quarter_deg: float = 35.0
    """With ``azimuth`` None: how far the camera stands to the side of straight in front (degrees)."""
    elevation: float = -20.0
    """Vertical angle in degrees (negative looks down)."""
    distance: float | None = None
    """Camera distance in metres; None fits the scene (fixed) or uses ``track_distance`` (track)."""
    track_distance: float = 4.0
    """Default distance of the tracking camera (m)."""
    track_smoothing: float = 0.5
    """Time constant (s) of the exponential smoothing of the tracked pelvis position; 0 follows exactly."""
    margin: float = 1.15
    """Extra room around the fitted scene (fixed camera), as a factor on the bounding radius."""


def ensure_offscreen_gl() -> None:
    """Use EGL when mujoco was imported without ``MUJOCO_GL`` on a machine without a display.

    MuJoCo binds its GL backend at import time; if something imported it before
    :mod:`inferact.viz` could set the default, it picked GLFW, which cannot open a
    window here. Swapping in the EGL context class keeps rendering headless.
    """
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # older layouts bind the backend elsewhere; nothing to fix
        return
    if platform.system() == "Linux" and getattr(gl_context, "_MUJOCO_GL", None) == "" and not os.environ.get("DISPLAY"):
        from mujoco.egl import GLContext

        gl_context.GLContext = GLContext


def resolve_objects(layout: Layout | None, objects: Mapping[str, ObjectSpec] | Iterable[ObjectSpec] | None) -> dict[str, ObjectSpec]:
    """The specs of every object a layout names, as a dict.

    With ``objects`` None, names are looked up in the built-in catalogue; an
    explicit table must contain every name the layout uses.
    """
    if objects is None:
        table: dict[str, ObjectSpec] = {}
    elif isinstance(objects, Mapping):
        table = dict(objects)
    else:
        table = {o.name: o for o in objects}
    if layout is None:
        return table
    for i, slot in enumerate(layout.slots):
        if slot.object is None or slot.object in table:
            continue
        if objects is not None:
            raise InferactError(f"layout slot {i} names object {slot.object!r}, which is not among the given objects {sorted(table)}")
        try:
            from inferact.scene.catalogue import get_object
        except ImportError as exc:
            raise InferactError(f"layout names object {slot.object!r} but no object table was given and the catalogue is unavailable ({exc})") from exc
        table[slot.object] = get_object(slot.object)
    return table


def scene_xml(layout: Layout | None, objects: Mapping[str, ObjectSpec], width: int, height: int) -> str:
    """MJCF of the humanoid, the floor and the layout's objects as static boxes, with an off-screen buffer of at least width x height."""
    parts = []
    if layout is not None:
        for i, slot in enumerate(layout.slots):
            if slot.object is not None:
                parts.append(static_object_xml(objects[slot.object], slot.placement, prefix=f"slot{i}", rgba=SLOT_RGBA[i % len(SLOT_RGBA)]))
    options = PhysicsOptions(offscreen_size=(max(640, width), max(480, height)))
    xml = world_xml(extra_worldbody="\n".join(parts), options=options)
    return xml.replace("<asset>", "<asset>\n" + SKYBOX_XML, 1)  # a sky instead of black behind the horizon


def build_scene_model(layout: Layout | None, objects: Mapping[str, ObjectSpec], width: int, height: int) -> mujoco.MjModel:
    """Compile :func:`scene_xml` and slant the sun so shadows show where feet and pelvis touch down.

    The shared world's straight-down directional light casts its shadows
    directly under each geom (invisible from the side) and shows shadow acne
    on the distant floor; a slanted sun with a wider shadow clip avoids both.
    """
    model = mujoco.MjModel.from_xml_string(scene_xml(layout, objects, width, height))
    sun = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_LIGHT, "sun")
    if sun >= 0:
        direction = np.array([-0.3, 0.3, -1.0])
        model.light_dir[sun] = direction / np.linalg.norm(direction)
        model.light_pos[sun] = (2.0, -2.0, 5.0)
    model.vis.map.shadowclip = 2.0
    return model


def scene_points(qpos: np.ndarray, layout: Layout | None, objects: Mapping[str, ObjectSpec]) -> np.ndarray:
    """Points (N, 3) the fixed camera must see: the root path at floor and head height, and every object box corner."""
    root = np.asarray(qpos)[:, :3]
    pts = [np.c_[root[:, :2], np.zeros(len(root))], np.c_[root[:, :2], np.full(len(root), CHARACTER_HEIGHT)]]
    if layout is not None:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        for slot in layout.slots:
            if slot.object is None:
                continue
            centers, half, rot = box_world_poses(objects[slot.object], slot.placement)
            for c, h in zip(centers, half):
                pts.append(c + (signs * h) @ rot.T)
    return np.concatenate(pts, axis=0)


def facing_heading(qpos: np.ndarray, settle_m: float = 0.05) -> float:
    """The character's facing (radians, world yaw of the pelvis' forward +x axis) while its pelvis is lowest.

    Taken over the frames whose pelvis is within ``settle_m`` of its lowest height, i.e. the
    seated or lying pose of an interaction (a chair's sitter faces away from the backrest);
    for a motion at a constant height, over every frame.
    """
    qpos = np.asarray(qpos, np.float64)
    z = qpos[:, 2]
    w, x, y, zq = (qpos[:, 3 + i] for i in range(4))
    # world direction of the body's +x axis, projected onto the floor
    fx, fy = 1 - 2 * (y * y + zq * zq), 2 * (x * y + w * zq)
    keep = z <= z.min() + settle_m
    return float(np.arctan2(np.sum(fy[keep]), np.sum(fx[keep])))


def front_azimuth(qpos: np.ndarray, three_quarter_deg: float = 35.0) -> float:
    """A camera azimuth (degrees) looking at the character's front, ``three_quarter_deg`` to its side."""
    return float(np.degrees(facing_heading(qpos)) + 180.0 + three_quarter_deg)


def resolve_azimuth(camera: "CameraConfig", qpos: np.ndarray) -> float:
    """The camera's azimuth, or the three-quarter front view of ``qpos`` when it is None."""
    return float(camera.azimuth) if camera.azimuth is not None else front_azimuth(qpos, camera.three_quarter_deg)


def fit_camera(points: np.ndarray, fovy_deg: float, aspect: float, config: CameraConfig) -> tuple[np.ndarray, float]:
    """Look-at point and distance so that the bounding sphere of ``points`` fills the narrower field of view."""
    lo, hi = points.min(0), points.max(0)
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(points - center, axis=1).max()), 0.5)
    half_v = np.deg2rad(fovy_deg) / 2
    half_h = np.arctan(np.tan(half_v) * aspect)
    distance = config.margin * radius / np.sin(min(half_v, half_h))
    return center, float(distance if config.distance is None else config.distance)


def tracking_lookat(qpos: np.ndarray, fps: float, smoothing: float) -> np.ndarray:
    """Per-frame look-at points (T, 3): the pelvis x, y smoothed over time, at mid-body height."""
    root = np.asarray(qpos, dtype=np.float64)[:, :3]
    out = np.empty_like(root)
    alpha = 1.0 if smoothing <= 0 else 1.0 - np.exp(-1.0 / (fps * smoothing))
    state = root[0, :2].copy()
    for t, p in enumerate(root):
        state += alpha * (p[:2] - state)
        out[t] = (state[0], state[1], 0.9)
    return out


TITLE_BAR_RGB = (25, 30, 40)
TITLE_BAR_ALPHA = 0.75


def draw_label(frame: np.ndarray, text: str) -> np.ndarray:
    """Write ``text`` on a dark title bar across the top of an RGB frame (white text, readable on the light sky)."""
    frame = np.array(frame, dtype=np.uint8, copy=True)
    scale = max(frame.shape[0] / 480.0, 0.4) * 0.7
    thick = max(1, int(round(2 * scale)))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
    pad = max(3, int(round(th * 0.45)))
    bar = min(frame.shape[0], th + base + 2 * pad)
    band = frame[:bar].astype(np.float32)
    frame[:bar] = (band * (1 - TITLE_BAR_ALPHA) + np.asarray(TITLE_BAR_RGB, np.float32) * TITLE_BAR_ALPHA).astype(np.uint8)
    cv2.putText(frame, text, (pad + 2, pad + th), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick, cv2.LINE_AA)
    return frame


MAX_RENDER_SIDE = 4096
"""Largest frame side (pixels): the off-screen buffer and every frame are allocated from it."""


def check_render_size(width: int, height: int) -> None:
    if width < 16 or height < 16 or width % 16 or height % 16:
        raise InferactError(f"render size {width}x{height} must be positive multiples of 16 (H.264 macro blocks), e.g. 480x368")
    if width > MAX_RENDER_SIDE or height > MAX_RENDER_SIDE:
        raise InferactError(f"render size {width}x{height} is larger than {MAX_RENDER_SIDE} pixels a side; pick e.g. 480x368")


def render_motion_frames(
    qpos: np.ndarray,
    layout: Layout | None = None,
    objects: Mapping[str, ObjectSpec] | Iterable[ObjectSpec] | None = None,
    width: int = 640,
    height: int = 480,
    camera: CameraConfig = CameraConfig(),
    fps: float = 30.0,
    frame_indices: Sequence[int] | None = None,
    label: str | None = None,
    shadows: bool = True,
    antialias: bool = True,
) -> Iterator[np.ndarray]:
    """Yield RGB frames (height, width, 3) uint8 of the humanoid posed at ``qpos`` (T, 35) among the layout's objects.

    ``frame_indices`` selects which qpos rows to render (e.g. every other one
    for a 60 fps clip in a 30 fps video); ``fps`` is the rate of ``qpos`` rows
    and only sets the tracking camera's smoothing. Inputs are validated before
    the GL context is created. ``shadows`` and ``antialias`` (4x multisampling)
    each roughly double the frame time on a software renderer.
    """
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != sk.QPOS_DIM or len(qpos) == 0:
        raise InferactError(f"qpos must have shape (T, {sk.QPOS_DIM}) with T >= 1, got {qpos.shape}")
    if not np.all(np.isfinite(qpos)):
        raise InferactError("qpos contains NaN or infinite values; fix the motion before rendering")
    if camera.mode not in ("fixed", "track"):
        raise InferactError(f"unknown camera mode {camera.mode!r}; use 'fixed' or 'track'")
    check_render_size(width, height)
    table = resolve_objects(layout, objects)
    indices = np.arange(len(qpos)) if frame_indices is None else np.asarray(frame_indices, dtype=int)
    if len(indices) and (indices.min() < 0 or indices.max() >= len(qpos)):
        raise InferactError(f"frame indices must lie in [0, {len(qpos) - 1}]")

    ensure_offscreen_gl()
    model = build_scene_model(layout, table, width, height)
    model.vis.quality.offsamples = 4 if antialias else 0
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = resolve_azimuth(camera, qpos[indices]), camera.elevation
    if camera.mode == "fixed":
        lookat, distance = fit_camera(scene_points(qpos[indices], layout, table), model.vis.global_.fovy, width / height, camera)
        lookats = np.broadcast_to(lookat, (len(qpos), 3))
    else:
        lookats = tracking_lookat(qpos, fps, camera.track_smoothing)
        distance = camera.track_distance if camera.distance is None else camera.distance
    cam.distance = distance
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # GL context creation: report the fix instead of a driver traceback
        raise InferactError(f"off-screen rendering is unavailable ({exc}); set MUJOCO_GL=egl (or osmesa) before starting Python") from exc
    try:
        for t in indices:
            data.qpos[: sk.QPOS_DIM] = qpos[t]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            cam.lookat[:] = lookats[t]
            renderer.update_scene(data, camera=cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
            frame = renderer.render()
            yield draw_label(frame, label) if label else frame
    finally:
        renderer.close()


def side_by_side(frame_lists: Sequence[Sequence[np.ndarray]], labels: Sequence[str] | None = None) -> list[np.ndarray]:
    """Join several frame sequences horizontally, frame by frame, with an optional label per panel.

    Shorter sequences hold their last frame (e.g. a simulation that fell and
    ended early next to the full reference). All panels must share a height.
    """
    if not frame_lists or any(len(f) == 0 for f in frame_lists):
        raise InferactError("side_by_side needs at least one non-empty frame sequence per panel")
    if labels is not None and len(labels) != len(frame_lists):
        raise InferactError(f"side_by_side got {len(labels)} labels for {len(frame_lists)} panels")
    heights = {np.asarray(f[0]).shape[0] for f in frame_lists}
    if len(heights) != 1:
        raise InferactError(f"side_by_side panels must have the same height, got {sorted(heights)}")
    length = max(len(f) for f in frame_lists)
    out = []
    for t in range(length):
        panels = []
        for i, frames in enumerate(frame_lists):
            panel = np.array(frames[min(t, len(frames) - 1)], dtype=np.uint8, copy=True)
            panels.append(draw_label(panel, labels[i]) if labels else panel)
        out.append(np.concatenate(panels, axis=1))
    return out
