"""H.264 mp4 writing through imageio-ffmpeg's bundled ffmpeg.

OpenCV's headless wheel has no H.264 encoder, and Rerun's ``AssetVideo`` and
browsers need H.264 in yuv420p, so every video the project writes goes
through here.
"""

from __future__ import annotations

import subprocess
from fractions import Fraction
from pathlib import Path
from typing import Iterable

import imageio_ffmpeg
import numpy as np

from inferact.errors import InferactError
from inferact.runs.atomic import writes_atomically

MACRO_BLOCK = 16  # H.264 macro-block size: frame sides are padded to a multiple of it


def pad_to_macro_block(frame: np.ndarray) -> np.ndarray:
    """Pad an (H, W, 3) frame with black at the bottom/right so both sides are multiples of 16."""
    h, w = frame.shape[:2]
    ph, pw = (-h) % MACRO_BLOCK, (-w) % MACRO_BLOCK
    if ph == 0 and pw == 0:
        return frame
    return np.pad(frame, ((0, ph), (0, pw), (0, 0)))


def _start_ffmpeg(path: Path, size: tuple[int, int], fps: float, quality: float) -> subprocess.Popen:
    """ffmpeg reading raw RGB frames from a pipe and writing H.264/yuv420p to ``path``.

    Started with ``start_new_session`` rather than imageio-ffmpeg's writer, whose ``preexec_fn``
    (keeping Ctrl-C away from ffmpeg) makes Python run its fork hooks: after JAX has started its
    threads (``inferact suite media``), JAX's hook prints an os.fork() deadlock warning into the log.
    A new session keeps Ctrl-C away just the same, without a Python-level fork.
    """
    crf = int((1 - quality / 10.0) * 51)  # imageio-ffmpeg's mapping of quality 0..10 to libx264's crf
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{size[0]}x{size[1]}",
           "-pix_fmt", "rgb24", "-r", str(Fraction(fps).limit_denominator()), "-i", "-", "-an", "-vcodec", "libx264",
           "-pix_fmt", "yuv420p", "-crf", str(crf), "-v", "error", str(path)]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


@writes_atomically
def write_h264(path: str | Path, frames: Iterable[np.ndarray], fps: float, quality: float = 6.0) -> int:
    """Encode RGB uint8 frames (H, W, 3; all the same size) as an H.264/yuv420p mp4; returns the frame count.

    Frames are consumed lazily, so a generator streams straight from the renderer to ffmpeg.
    """
    if not fps > 0:
        raise InferactError(f"video fps must be > 0, got {fps}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    proc = None
    size = None
    count = 0
    try:
        for frame in frames:
            frame = np.asarray(frame)
            if frame.ndim != 3 or frame.shape[2] != 3:
                raise InferactError(f"video frames must be (H, W, 3) RGB arrays, got shape {frame.shape}")
            frame = pad_to_macro_block(np.ascontiguousarray(frame, dtype=np.uint8))
            if proc is None:
                size = (frame.shape[1], frame.shape[0])
                proc = _start_ffmpeg(path, size, float(fps), quality)
            elif (frame.shape[1], frame.shape[0]) != size:
                raise InferactError(f"video frame {count} has size {frame.shape[1]}x{frame.shape[0]}, expected {size[0]}x{size[1]}")
            try:
                proc.stdin.write(frame.tobytes())
            except BrokenPipeError:
                break  # ffmpeg died; its message is reported below
            count += 1
    finally:
        if proc is not None:
            try:
                proc.stdin.close()
            except BrokenPipeError:
                pass
            err = proc.stderr.read().decode(errors="replace").strip()
            if proc.wait() != 0 and count:
                raise InferactError(f"ffmpeg could not write {path}: {err.splitlines()[-1] if err else 'exit ' + str(proc.returncode)}")
    if count == 0:
        raise InferactError(f"no frames to write to {path}; the motion is empty")
    return count
