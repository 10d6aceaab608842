"""Off-screen MuJoCo rendering of a kinematic motion (qpos per frame) among static furniture.

Frames come from ``mujoco.Renderer`` on an EGL context (headless). The camera
is either fixed, framing the whole root trajectory and every object, or
tracking the pelvis at a fixed distance. Labels drawn into the frames,
:func:`greyed` and :func:`grid` make the comparison videos (the reference
next to every method).
"""

from __future__ import annotations

import functools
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
from inferact.character.mjcf import world_xml  # noqa: E402
from inferact.errors import InferactError  # noqa: E402
from inferact.scene.placement import box_world_poses, static_object_xml  # noqa: E402
from inferact.scene.types import Layout, ObjectSpec  # noqa: E402

# distinct, muted colours for object slots 0, 1, 2, ...
SLOT_RGBA = ("0.45 0.55 0.75 1", "0.75 0.55 0.40 1", "0.50 0.70 0.50 1", "0.70 0.50 0.70 1")
SKYBOX_XML = '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.7 0.85" rgb2="0.95 0.95 0.97" width="256" height="256"/>'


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
    margin: float = 1.08
    """Extra room around the fitted scene (fixed camera), as a factor on its projected extent."""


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
    xml = world_xml(extra_worldbody="\n".join(parts), offscreen_size=(max(640, width), max(480, height)))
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


def _geom_reach() -> np.ndarray:
    """Per humanoid geom (skeleton order), how far it reaches from its centre: radius (+ half a capsule's length)."""
    out = []
    for g in (g for b in sk.BODIES for g in b.geoms):
        if g.kind == "capsule":
            out.append(g.size[0] + 0.5 * float(np.linalg.norm(np.subtract(g.fromto[3:], g.fromto[:3]))))
        else:
            out.append(max(g.size))
    return np.asarray(out)


def scene_points(qpos: np.ndarray, layout: Layout | None, objects: Mapping[str, ObjectSpec]) -> np.ndarray:
    """Points (N, 3) the fixed camera must see: every humanoid geom of every frame, pushed out by its reach along each
    axis (a bounding box of the body, not just its root), and every object box corner."""
    from inferact.character.kinematics import geom_poses

    centres = geom_poses(np.asarray(qpos, np.float64))[0]  # (T, G, 3)
    reach = _geom_reach()[None, :, None]
    pts = [centres.reshape(-1, 3)] + [(centres + sign * reach * axis).reshape(-1, 3)
                                      for axis in np.eye(3) for sign in (-1.0, 1.0)]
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


def camera_axes(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of a MuJoCo free camera at ``azimuth`` / ``elevation`` (degrees)."""
    a, e = np.radians(azimuth), np.radians(elevation)
    forward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    up = np.array([-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)])
    return forward, np.cross(forward, up), up


def fit_camera(points: np.ndarray, fovy_deg: float, aspect: float, config: CameraConfig, azimuth: float,
               top: float = 0.0) -> tuple[np.ndarray, float]:
    """Look-at point and distance so that ``points``, seen from ``azimuth`` and ``config.elevation``, fill the frame.

    The projected extent (not a bounding sphere, which left the figure small and low under the
    downward view) is centred in the frame less its top ``top`` fraction (the title bar) and fills it
    up to ``config.margin``. A few fixed-point steps: move the look-at point by the projected offset,
    scale the distance by the projected size.
    """
    points = np.asarray(points, np.float64)
    forward, right, up = camera_axes(azimuth, config.elevation)
    ty = np.tan(np.radians(fovy_deg) / 2)
    tx = ty * aspect
    y_lo, y_hi = -ty, ty * (1 - 2 * top)  # the frame below the bar, in tangent units
    center = (points.min(0) + points.max(0)) / 2
    radius = max(float(np.linalg.norm(points - center, axis=1).max()), 0.5)
    distance = config.margin * radius / np.sin(np.arctan(min(tx, ty)))  # the old sphere fit: every point in front
    for _ in range(8):
        rel = points - (center - distance * forward)
        depth = np.maximum(rel @ forward, 1e-3)
        x, y = rel @ right / depth, rel @ up / depth
        scale = config.margin * max((x.max() - x.min()) / (2 * tx), (y.max() - y.min()) / (y_hi - y_lo))
        center = center + distance * ((x.max() + x.min()) / 2 * right + ((y.max() + y.min()) - (y_lo + y_hi)) / 2 * up)
        distance = max(distance * scale, 0.5)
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
END_BAR_RGB = (150, 30, 30)
TITLE_BAR_ALPHA = 0.75
LABEL_MIN_PX = 20
"""Smallest label text height (pixels): a 2x2 grid of 320x240 panels shown at 1080p still reads."""
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def label_px(frame_height: int) -> int:
    """Text height of a frame's labels: 3.5 % of its height, at least :data:`LABEL_MIN_PX` (a quarter of a tiny frame)."""
    return int(min(max(LABEL_MIN_PX, round(0.035 * frame_height)), max(frame_height // 4, 4)))


def _cap_height(scale: float, thick: int) -> int:
    """Pixel rows a capital 'H' covers when drawn at this font scale and stroke."""
    img = np.zeros((int(60 * scale) + 20, int(40 * scale) + 20), np.uint8)
    cv2.putText(img, "H", (5, img.shape[0] - 10), _FONT, scale, 255, thick, cv2.LINE_AA)
    return int((img > 127).any(axis=1).sum())


@functools.lru_cache(maxsize=64)
def _label_metrics(px: int) -> tuple[float, int, int, int, int]:
    """(font scale, stroke, capital height, descender, padding) of text whose capitals are ``px`` pixels tall (measured:
    OpenCV's nominal text height is not the drawn glyphs' height)."""
    scale = px / 30.0
    while True:
        thick = max(1, int(1.5 * scale))
        if _cap_height(scale, thick) >= px:
            break
        scale *= 1.04
    return scale, thick, px, int(np.ceil(0.35 * px)), max(3, int(round(0.3 * px)))


def label_bar_height(frame_height: int, lines: int = 1) -> int:
    """Pixels a label of ``lines`` lines covers at the top of a frame this tall (cameras leave it free)."""
    _, _, th, base, pad = _label_metrics(label_px(frame_height))
    return lines * (th + base + pad) + pad


def draw_label(frame: np.ndarray, text: str | Sequence[str], bottom: bool = False, bar_rgb=TITLE_BAR_RGB,
               px: int | None = None) -> np.ndarray:
    """Write ``text`` (one string or several lines) in white on a dark bar across the top (or bottom) of an RGB frame.

    The text is :func:`label_px` tall (readable on the light sky and at 1080p); a line too wide for the
    frame is cut with ``..`` rather than shrunk below that.
    """
    frame = np.array(frame, dtype=np.uint8, copy=True)
    lines = [text] if isinstance(text, str) else list(text)
    scale, thick, th, base, pad = _label_metrics(px or label_px(frame.shape[0]))
    bar = min(frame.shape[0], len(lines) * (th + base + pad) + pad)
    rows = slice(frame.shape[0] - bar, None) if bottom else slice(0, bar)
    band = frame[rows].astype(np.float32)
    frame[rows] = (band * (1 - TITLE_BAR_ALPHA) + np.asarray(bar_rgb, np.float32) * TITLE_BAR_ALPHA).astype(np.uint8)
    top = frame.shape[0] - bar if bottom else 0
    for i, line in enumerate(lines):
        while len(line) > 3 and cv2.getTextSize(line, _FONT, scale, thick)[0][0] > frame.shape[1] - 2 * pad:
            line = line[:-3] + ".."
        y = top + pad + th + i * (th + base + pad)
        cv2.putText(frame, line, (pad + 2, y), _FONT, scale, (255, 255, 255), thick, cv2.LINE_AA)
    return frame


def wrap_lines(lines: Sequence[str], width: int, px: int) -> list[str]:
    """``lines`` broken so each fits ``width`` pixels at text ``px`` tall (a title is wrapped, not cut): after a comma
    where one is near, else at a space."""
    scale, thick, _, _, pad = _label_metrics(px)

    def fits(text: str) -> bool:
        return cv2.getTextSize(text, _FONT, scale, thick)[0][0] <= width - 2 * pad - 2

    def greedy(parts: list[str]) -> list[str]:
        out, current = [], ""
        for part in parts:
            trial = f"{current} {part}" if current else part
            if current and not fits(trial):
                out.append(current)
                trial = part
            current = trial
        return out + [current]

    out = []
    for line in lines:
        clauses = line.split(", ")
        for joined in greedy([c + "," for c in clauses[:-1]] + clauses[-1:]):
            out += [joined] if fits(joined) else greedy(joined.split(" "))
    return out


def greyed(frame: np.ndarray) -> np.ndarray:
    """The frame in light grey tones: a panel whose episode has ended, held so it is not taken for a still character."""
    lum = np.asarray(frame, np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    return np.repeat((90 + 0.5 * lum)[..., None], 3, axis=2).astype(np.uint8)


def grid(panels: Sequence[np.ndarray], cols: int) -> np.ndarray:
    """Panels (all one size) in rows of ``cols``, left to right, top to bottom; empty places dark."""
    if not panels:
        raise InferactError("a grid needs at least one panel")
    h, w = np.asarray(panels[0]).shape[:2]
    if any(np.asarray(p).shape[:2] != (h, w) for p in panels):
        raise InferactError(f"grid panels must all be {w}x{h}")
    rows = -(-len(panels) // cols)
    out = np.full((rows * h, cols * w, 3), 30, np.uint8)
    for i, p in enumerate(panels):
        r, c = divmod(i, cols)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = p
    return out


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
    label: str | Sequence[str] | None = None,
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

    lines = wrap_lines([label] if isinstance(label, str) else label, width, label_px(height)) if label else []
    ensure_offscreen_gl()
    model = build_scene_model(layout, table, width, height)
    model.vis.quality.offsamples = 4 if antialias else 0
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = resolve_azimuth(camera, qpos[indices]), camera.elevation
    if camera.mode == "fixed":
        top = label_bar_height(height, len(lines)) / height if label else 0.0
        lookat, distance = fit_camera(scene_points(qpos[indices], layout, table), model.vis.global_.fovy, width / height,
                                      camera, cam.azimuth, top)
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
            yield draw_label(frame, lines) if lines else frame
    finally:
        renderer.close()
