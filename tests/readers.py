"""Readers of the product's output formats, used only to check what the exporters and writers produce.

- :func:`read_bvh`: parses any BVH and runs its forward kinematics (checks :mod:`inferact.export.bvh`);
- :func:`probe_video`: decodes a video completely (checks :mod:`inferact.viz.video`);
- :func:`read_events`: the scalars of a TensorBoard event file (checks :mod:`inferact.runs.tensorboard_log`).
"""

from __future__ import annotations

import re
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from scipy.spatial.transform import Rotation

from inferact.errors import InferactError

_AXIS = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


@dataclass
class BVHMotion:
    """A BVH file read back: joint names, parents, and world joint positions per frame (file axes)."""

    names: list[str]
    parents: list[int]
    frame_time: float
    positions: np.ndarray
    """(T, J, 3) world positions of the joints (End Sites left out)."""


def read_bvh(path: str | Path) -> BVHMotion:
    """Parse any BVH (channels in any order) and run its forward kinematics."""
    tokens = Path(path).read_text().split()
    names, parents, offsets, channels = [], [], [], []
    stack, i = [], 0
    pending_end = False
    while tokens[i] != "MOTION":
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append(np.zeros(3))
            channels.append([])
            i += 2
        elif tok == "End":
            pending_end, i = True, i + 2
        elif tok == "{":
            stack.append(None if pending_end else len(names) - 1)
            pending_end, i = False, i + 1
        elif tok == "}":
            stack.pop()
            i += 1
        elif tok == "OFFSET":
            if stack[-1] is not None:
                offsets[stack[-1]] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            channels[stack[-1]] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            i += 1
    frames = int(tokens[i + 2])
    frame_time = float(tokens[i + 5])
    data = np.array([float(x) for x in tokens[i + 6:]]).reshape(frames, -1)
    positions = np.zeros((frames, len(names), 3))
    world_rot = np.zeros((frames, len(names), 3, 3))
    col = 0
    for j in range(len(names)):
        trans = np.tile(offsets[j], (frames, 1))
        rot = np.tile(np.eye(3), (frames, 1, 1))
        for ch in channels[j]:
            v = data[:, col]
            col += 1
            if ch.endswith("position"):
                trans[:, "XYZ".index(ch[0])] += v
            else:
                rot = rot @ Rotation.from_rotvec(np.radians(v)[:, None] * _AXIS[ch[0]]).as_matrix()
        p = parents[j]
        if p < 0:
            positions[:, j], world_rot[:, j] = trans, rot
        else:
            positions[:, j] = positions[:, p] + np.einsum("tij,tj->ti", world_rot[:, p], trans)
            world_rot[:, j] = world_rot[:, p] @ rot
    return BVHMotion(names, parents, frame_time, positions)


def probe_video(path: str | Path) -> dict:
    """Decode a video completely and report ``codec``, ``width``, ``height``, ``frames`` (decoded count) and ``fps``.

    Decoding every frame (rather than trusting the container header) is what
    proves the file is playable.
    """
    path = Path(path)
    if not path.is_file():
        raise InferactError(f"video {path} does not exist")
    header = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                            capture_output=True, text=True).stderr
    match = re.search(r"Video: (\w+)", header)
    if match is None:
        raise InferactError(f"{path} has no video stream; re-render it")
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = sum(1 for _ in reader)
    pix = re.search(r"Video: \w+[^,]*, (\w+)", header)
    return {
        "codec": match.group(1),
        "pix_fmt": pix.group(1) if pix else "",
        "width": int(width),
        "height": int(height),
        "frames": frames,
        "fps": float(meta["fps"]),
    }


def read_events(path: Path) -> dict[str, list[tuple[int, float]]]:
    """Scalars of an event file, by tag: [(step, value), ...] in file order.

    Reads the TFRecord framing (length, crc, payload, crc) and tensorboardX's Event
    protobuf, so it needs neither TensorFlow nor the tensorboard package.
    """
    from tensorboardX.proto.event_pb2 import Event

    data = Path(path).read_bytes()
    out: dict[str, list[tuple[int, float]]] = {}
    pos = 0
    while pos + 12 <= len(data):
        (length,) = struct.unpack("<Q", data[pos:pos + 8])
        payload = data[pos + 12:pos + 12 + length]
        pos += 12 + length + 4
        event = Event.FromString(payload)
        for v in event.summary.value:
            if v.HasField("simple_value"):
                out.setdefault(v.tag, []).append((int(event.step), float(v.simple_value)))
            elif v.HasField("tensor") and v.tensor.float_val:
                out.setdefault(v.tag, []).append((int(event.step), float(v.tensor.float_val[0])))
    return out
