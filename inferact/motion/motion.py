"""The project's motion record: what every loader produces and every consumer reads.

A :class:`Motion` is sampled at the control rate and stores the humanoid's
generalised coordinates plus derived quantities. The ``.npz`` form (see
:func:`save_npz`) is the project's own file format and the CLI contract of
``inferact motion export``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inferact.character import skeleton as sk
from inferact.errors import InferactError


@dataclass
class GroundTruthObject:
    """Ground-truth support geometry of a procedural motion (one object slot)."""

    category: str
    """Object category: chair, stool, sofa, bed, table, box, ..."""
    support_height: float
    """Height of the supporting surface (seat top, bed top, box top) in metres."""
    x: float
    y: float
    yaw: float
    """Placement of the object's origin on the floor (metres) and its yaw (radians)."""
    size: tuple[float, float, float] = (0.5, 0.5, 0.45)
    """Extent (width, depth, height) of the support box used to generate the motion."""


@dataclass
class Motion:
    """A reference motion at a fixed rate, in the humanoid's coordinates."""

    name: str
    fps: float
    qpos: np.ndarray  # (T, 35): root pos, root quat wxyz, 28 hinge angles (model order)
    qvel: np.ndarray  # (T, 34): root lin vel (world), root ang vel (local, MuJoCo convention), 28 hinge rates
    body_pos: np.ndarray  # (T, 15, 3) world positions of the body frames (MuJoCo FK)
    contact: np.ndarray  # (T,) bool: frame is supported by something other than the floor
    body_names: tuple[str, ...] = sk.BODY_NAMES
    source: str = ""
    layout: list[GroundTruthObject] = field(default_factory=list)  # ground truth, procedural motions only
    contact_gt: np.ndarray | None = None  # (T,) ground-truth contact labels, procedural motions only

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    def __post_init__(self):
        T = self.qpos.shape[0]
        shapes = {"qpos": (T, sk.QPOS_DIM), "qvel": (T, sk.QVEL_DIM), "body_pos": (T, sk.NUM_BODIES, 3), "contact": (T,)}
        for key, shape in shapes.items():
            value = getattr(self, key)
            if value.shape != shape:
                raise InferactError(f"motion {self.name!r}: {key} has shape {value.shape}, expected {shape}")
        for key in ("qpos", "qvel", "body_pos"):
            if not np.all(np.isfinite(getattr(self, key))):
                raise InferactError(f"motion {self.name!r}: {key} contains NaN or infinite values; fix or re-export the clip")
        if not self.fps > 0:
            raise InferactError(f"motion {self.name!r}: fps must be > 0, got {self.fps}")


def save_npz(motion: Motion, path: str | Path) -> None:
    """Write the project's ``.npz`` (keys: fps, qpos, qvel, body_names, body_pos, contact [, layout, contact_gt])."""
    extra = {}
    if motion.layout:
        extra["layout"] = np.array(
            [[o.support_height, o.x, o.y, o.yaw, *o.size] for o in motion.layout], dtype=np.float64
        )
        extra["layout_category"] = np.array([o.category for o in motion.layout])
    if motion.contact_gt is not None:
        extra["contact_gt"] = motion.contact_gt.astype(bool)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        fps=np.float64(motion.fps),
        qpos=motion.qpos.astype(np.float64),
        qvel=motion.qvel.astype(np.float64),
        body_names=np.array(motion.body_names),
        body_pos=motion.body_pos.astype(np.float64),
        contact=motion.contact.astype(bool),
        name=np.array(motion.name),
        **extra,
    )
