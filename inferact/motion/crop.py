"""Cropping: by time, and to the automatically detected interaction window (sitting or lying).

Whole captures walk in, interact, and walk out; the layout optimiser only needs
the interaction plus a few seconds of approach and departure. The detector is
purely kinematic and uses only body positions, so it works for every loader:

* **sit**: the pelvis is clearly below standing height, near-static, and the
  torso (pelvis -> head) is within ``sit_max_tilt_deg`` of vertical;
* **lie**: the torso is near horizontal and the pelvis is low, or the legs do
  not hold it up (pelvis close to the feet), e.g. lying on a high bed.

A pose must hold for ``min_hold_s`` to count, so crouches in jumps do not.

A window's margins reach back (and forward) to an upright frame: a clip must not begin mid-descent,
where reference-state initialisation and the frame-0 evaluation would start the character falling.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.motion import Motion

PELVIS, HEAD = sk.BODY_NAMES.index("pelvis"), sk.BODY_NAMES.index("head")
FEET = (sk.BODY_NAMES.index("right_foot"), sk.BODY_NAMES.index("left_foot"))
# pelvis height of the model standing straight: thigh + shin offsets + foot box below the ankle
STANDING_PELVIS_HEIGHT = float(-sk.BODY_OFFSETS[sk.BODY_NAMES.index("right_shin"), 2] - sk.BODY_OFFSETS[FEET[0], 2] + 0.05)

POSE_NONE, POSE_SIT, POSE_LIE = 0, 1, 2
POSE_KINDS = ("none", "sit", "lie")


@dataclass(frozen=True)
class WindowConfig:
    """Thresholds of the sit/lie detector and the margins of the crop."""

    margin_s: float = 2.0
    """Seconds kept before the pose starts and after it ends (at least; see ``upright_height_ratio``)."""
    upright_height_ratio: float = 0.95
    """A window starts and ends on an upright frame: pelvis at least this fraction of the standing
    height and torso within ``upright_max_tilt_deg`` of vertical. If the margin lands mid-descent
    (a slow lie-down), the start moves back to the last upright frame before it (the end forward)."""
    upright_max_tilt_deg: float = 20.0
    """Torso tilt limit of an upright frame."""
    min_hold_s: float = 1.0
    """A sit or lie pose must last this long to count as an interaction."""
    merge_gap_s: float = 1.0
    """Interaction runs closer than this are merged into one window."""
    sit_height_ratio: float = 0.72
    """Sitting: pelvis below this fraction of the standing pelvis height."""
    sit_max_tilt_deg: float = 55.0
    """Sitting: torso at most this far from vertical (people lean back in armchairs)."""
    lie_min_tilt_deg: float = 60.0
    """Lying: torso at least this far from vertical."""
    lie_height_ratio: float = 0.8
    """Lying: pelvis below this fraction of standing height, or ..."""
    lie_leg_ratio: float = 0.5
    """... the pelvis less than this fraction of standing height above the lowest foot (legs not holding it up)."""
    max_pelvis_speed: float = 0.25
    """Sitting and lying poses are near-static: pelvis speed below this (m/s, smoothed over 0.5 s)."""


@dataclass(frozen=True)
class Window:
    """One interaction window of a clip, in seconds from the clip start."""

    start_s: float
    end_s: float
    kind: str
    """"sit", "lie", or "none" (the whole clip, when nothing was detected)."""


def smooth(values: np.ndarray, fps: float, seconds: float) -> np.ndarray:
    """Centred moving average over ``seconds`` along axis 0 (edges use the available frames).

    Frame i averages frames [i - w // 2, i + (w - 1) // 2] clipped to the clip, for a window of w
    frames; clips shorter than the window just average over what they have (cumulative sums,
    so the output always has the input's length).
    """
    values = np.asarray(values, dtype=np.float64)
    width = max(1, int(round(seconds * fps)))
    n = len(values)
    if width <= 1 or n < 2:
        return values
    flat = values.reshape(n, -1)
    csum = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(flat, axis=0)])
    i = np.arange(n)
    lo = np.clip(i - width // 2, 0, n)
    hi = np.clip(i + (width - 1) // 2 + 1, 0, n)
    return ((csum[hi] - csum[lo]) / (hi - lo)[:, None]).reshape(values.shape)


def body_speed(body_pos: np.ndarray, fps: float, seconds: float = 0.2) -> np.ndarray:
    """Smoothed speed (T, 15) of every body in m/s."""
    vel = np.gradient(body_pos, 1.0 / fps, axis=0) if len(body_pos) > 1 else np.zeros_like(body_pos)
    return smooth(np.linalg.norm(vel, axis=-1), fps, seconds)


def torso_tilt_deg(body_pos: np.ndarray) -> np.ndarray:
    """Angle (T,) in degrees between the pelvis -> head direction and the vertical."""
    up = body_pos[:, HEAD] - body_pos[:, PELVIS]
    return np.degrees(np.arccos(np.clip(up[:, 2] / np.maximum(np.linalg.norm(up, axis=-1), 1e-9), -1.0, 1.0)))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges [a, b) where mask is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _keep_long_runs(mask: np.ndarray, min_len: int) -> np.ndarray:
    out = np.zeros_like(mask)
    for a, b in _runs(mask):
        if b - a >= min_len:
            out[a:b] = True
    return out


def pose_labels(motion: Motion, config: WindowConfig = WindowConfig()) -> np.ndarray:
    """Per-frame pose (T,) int: POSE_NONE, POSE_SIT or POSE_LIE, each held for at least ``min_hold_s``."""
    pos = motion.body_pos
    pelvis_z = smooth(pos[:, PELVIS, 2], motion.fps, 0.2)
    tilt = smooth(torso_tilt_deg(pos), motion.fps, 0.2)
    feet_z = pos[:, FEET, 2].min(axis=1)
    speed = smooth(body_speed(pos, motion.fps)[:, PELVIS], motion.fps, 0.5)
    static = speed < config.max_pelvis_speed
    h = STANDING_PELVIS_HEIGHT
    sit = static & (pelvis_z < config.sit_height_ratio * h) & (tilt <= config.sit_max_tilt_deg)
    lie = static & (tilt >= config.lie_min_tilt_deg) & (
        (pelvis_z < config.lie_height_ratio * h) | (pelvis_z - feet_z < config.lie_leg_ratio * h)
    )
    min_len = max(1, int(round(config.min_hold_s * motion.fps)))
    labels = np.full(motion.num_frames, POSE_NONE, dtype=np.int8)
    labels[_keep_long_runs(sit, min_len)] = POSE_SIT
    labels[_keep_long_runs(lie, min_len)] = POSE_LIE
    return labels


def upright_frames(motion: Motion, config: WindowConfig = WindowConfig()) -> np.ndarray:
    """Frames (T,) bool where the character stands or walks upright (see ``WindowConfig.upright_height_ratio``)."""
    pelvis_z = smooth(motion.body_pos[:, PELVIS, 2], motion.fps, 0.2)
    tilt = smooth(torso_tilt_deg(motion.body_pos), motion.fps, 0.2)
    return (pelvis_z >= config.upright_height_ratio * STANDING_PELVIS_HEIGHT) & (tilt <= config.upright_max_tilt_deg)


def _extend_to_upright(upright: np.ndarray, first: int, last: int) -> tuple[int, int]:
    """Move ``first`` back to the last upright frame at or before it and ``last`` forward to the first
    upright frame at or after it (unchanged where the clip has none on that side)."""
    before = np.flatnonzero(upright[: first + 1])
    after = np.flatnonzero(upright[last:])
    return (int(before[-1]) if len(before) else first), (last + int(after[0]) if len(after) else last)


def interaction_windows(motion: Motion, config: WindowConfig = WindowConfig()) -> list[Window]:
    """Sit / lie windows of a clip, each from ``margin_s`` before the pose to ``margin_s`` after it ends,
    stretched to upright frames on both sides (:func:`upright_frames`).

    Runs of interaction frames closer than ``merge_gap_s`` are merged (a person
    sits on the edge, then lies back); a merged window is "lie" when it holds a
    lying pose, else "sit". With no interaction, one "none" window covers the clip.
    """
    labels = pose_labels(motion, config)
    active = labels != POSE_NONE
    gap = int(round(config.merge_gap_s * motion.fps))
    runs = _runs(active)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] <= gap:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    if not merged:
        return [Window(0.0, float(motion.duration), "none")]
    windows = []
    upright = upright_frames(motion, config)
    margin = int(round(config.margin_s * motion.fps))
    for a, b in merged:
        kind = "lie" if np.any(labels[a:b] == POSE_LIE) else "sit"
        first, last = _extend_to_upright(upright, max(0, a - margin), min(motion.num_frames - 1, b - 1 + margin))
        windows.append(Window(float(first / motion.fps), float(last / motion.fps), kind))
    # margins can make neighbouring windows overlap: fuse those
    fused = [windows[0]]
    for w in windows[1:]:
        if w.start_s <= fused[-1].end_s:
            kind = "lie" if "lie" in (w.kind, fused[-1].kind) else "sit"
            fused[-1] = Window(fused[-1].start_s, w.end_s, kind)
        else:
            fused.append(w)
    return fused


def crop_frames(motion: Motion, first: int, stop: int) -> Motion:
    """Frames [first, stop) of a motion (velocities keep their central differences from the full clip)."""
    sl = slice(first, stop)
    return replace(
        motion,
        qpos=motion.qpos[sl].copy(),
        qvel=motion.qvel[sl].copy(),
        body_pos=motion.body_pos[sl].copy(),
        contact=motion.contact[sl].copy(),
        contact_gt=None if motion.contact_gt is None else motion.contact_gt[sl].copy(),
    )


def crop_time(motion: Motion, start: float | None = None, end: float | None = None) -> Motion:
    """Crop to [start, end] seconds (None = clip start / end); raises on out-of-range or empty bounds."""
    duration = motion.duration
    tol = 0.5 / motion.fps
    s = 0.0 if start is None else float(start)
    e = duration if end is None else float(end)
    if not (np.isfinite(s) and np.isfinite(e)):
        raise InferactError(f"crop bounds must be finite numbers, got start={start}, end={end}")
    if s < 0 or s > duration + tol:
        raise InferactError(f"--start {s:g} s is outside the clip (0 to {duration:.2f} s); pick a start inside it")
    if e < 0 or e > duration + tol:
        raise InferactError(f"--end {e:g} s is outside the clip (0 to {duration:.2f} s); pick an end inside it")
    if e <= s:
        raise InferactError(f"--end {e:g} s must be after --start {s:g} s")
    first = int(np.ceil(s * motion.fps - 1e-3))  # tolerate rounded bounds (1e-3 frame)
    last = min(motion.num_frames - 1, int(np.floor(e * motion.fps + 1e-3)))
    return crop_frames(motion, first, last + 1)


def crop_auto(motion: Motion, config: WindowConfig = WindowConfig()) -> tuple[Motion, Window]:
    """Crop to the first detected interaction window; returns the clip unchanged (window "none") if there is none."""
    window = interaction_windows(motion, config)[0]
    if window.kind == "none":
        return motion, window
    return crop_time(motion, window.start_s, window.end_s), window
