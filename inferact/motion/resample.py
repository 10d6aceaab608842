"""Resample clips to the control rate: linear interpolation of positions and angles, slerp of rotations."""

from __future__ import annotations

import numpy as np

from inferact.errors import InferactError
from inferact.motion import rotations as rot

FPS_RANGE = (10.0, 240.0)
"""Resampling rates a user may ask for (motion loading, synthesis, SUMMON): memory grows with the rate."""
MAX_FRAMES = 1_000_000
"""Most frames a resampled clip may have (9 h at 30 fps); checked before anything is allocated."""


def check_fps(fps, name: str = "fps") -> float:
    """A resampling rate within :data:`FPS_RANGE`, as a float."""
    lo, hi = FPS_RANGE
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise InferactError(f"{name} must be a number, got {fps!r}; use e.g. 30") from None
    if not (np.isfinite(fps) and lo <= fps <= hi):
        raise InferactError(f"{name} {fps:g} is outside the supported range [{lo:g}, {hi:g}]; use e.g. 30")
    return fps


def sample_times(num_frames: int, src_fps: float, fps: float) -> np.ndarray:
    """Times (s) of the output frames: 0, 1/fps, ... up to the last source frame (inclusive when it falls on the grid)."""
    if not (np.isfinite(fps) and fps > 0):
        raise InferactError(f"fps must be > 0, got {fps}")
    if not (np.isfinite(src_fps) and src_fps > 0):
        raise InferactError(f"the clip's own fps must be > 0, got {src_fps}; the file is corrupt")
    duration = (num_frames - 1) / src_fps
    frames = np.floor(duration * fps + 1e-6) + 1
    if not frames <= MAX_FRAMES:
        raise InferactError(f"resampling {num_frames} frames at {src_fps:g} fps to {fps:g} fps gives {frames:.3g} frames "
                            f"(more than {MAX_FRAMES}); the clip's fps is wrong or the clip is too long, crop it first")
    count = int(frames)
    return np.arange(count) / fps


def _bracket(times: np.ndarray, num_frames: int, src_fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source indices i0, i1 and fraction u with value(t) = lerp(frame[i0], frame[i1], u)."""
    s = np.clip(times * src_fps, 0.0, num_frames - 1)
    i0 = np.floor(s + 1e-9).astype(np.int64)
    i0 = np.minimum(i0, num_frames - 1)
    i1 = np.minimum(i0 + 1, num_frames - 1)
    u = np.clip(s - i0, 0.0, 1.0)
    return i0, i1, u


def lerp_frames(values: np.ndarray, src_fps: float, times: np.ndarray) -> np.ndarray:
    """Linearly interpolate per-frame values (T, ...) sampled at src_fps to the given times."""
    i0, i1, u = _bracket(times, len(values), src_fps)
    u = u.reshape((-1,) + (1,) * (values.ndim - 1))
    return (1 - u) * values[i0] + u * values[i1]


def slerp_frames(quats: np.ndarray, src_fps: float, times: np.ndarray) -> np.ndarray:
    """Slerp xyzw quaternions (T, ..., 4) sampled at src_fps to the given times."""
    i0, i1, u = _bracket(times, len(quats), src_fps)
    u = u.reshape((-1,) + (1,) * (quats.ndim - 2))
    return rot.make_continuous(rot.slerp(quats[i0], quats[i1], np.broadcast_to(u, quats[i0].shape[:-1])))


def resample_qpos(qpos: np.ndarray, src_fps: float, fps: float) -> np.ndarray:
    """Resample a humanoid qpos track (T, 35): lerp root position and hinges, slerp the wxyz root quaternion."""
    times = sample_times(len(qpos), src_fps, fps)
    if np.isclose(src_fps, fps):
        return np.array(qpos[: len(times)], dtype=np.float64)
    out = lerp_frames(qpos, src_fps, times)
    quat = slerp_frames(rot.wxyz_to_xyzw(rot.make_continuous(qpos[:, 3:7])), src_fps, times)
    out[:, 3:7] = rot.xyzw_to_wxyz(quat)
    return out
