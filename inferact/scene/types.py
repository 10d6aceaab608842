"""Furniture and layout types shared by the catalogue, the simulator, the baselines and the renderer.

An object lives in its own frame: origin on the floor at the centre of its
footprint, z up, its "front" (where a sitter's knees go) facing +y before yaw.
Its collision proxy is a union of at most ``MAX_BOXES`` axis-aligned boxes in
that frame (yawed together with the object), so the simulator can give every
object slot a fixed set of box geoms and only change their sizes and poses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

MAX_BOXES = 8
CATEGORIES = ("chair", "stool", "sofa", "table", "bed", "other")


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the object frame."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]


@dataclass(frozen=True)
class ObjectSpec:
    """One catalogue object."""

    name: str
    category: str
    """One of :data:`CATEGORIES`."""
    boxes: tuple[Box, ...]
    """Collision proxy: at most :data:`MAX_BOXES` boxes."""
    support_height: float
    """Height of the surface a person sits or lies on (seat, mattress, table top), metres."""
    mesh_factory: Callable[[], "object"] | None = field(default=None, compare=False, repr=False)
    """Returns the render mesh (a ``trimesh.Trimesh``); the box union itself when None."""
    source: str = "builtin"
    support_center: tuple[float, float] = (0.0, 0.0)
    """Object-frame (x, y) of the middle of the support surface (where the pelvis or the hands go)."""

    @property
    def footprint(self) -> tuple[float, float]:
        """Extent in x and y (metres) of the proxy."""
        lo, hi = self.bounds
        return float(hi[0] - lo[0]), float(hi[1] - lo[1])

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.array([b.center for b in self.boxes])
        h = np.array([b.half_size for b in self.boxes])
        return (c - h).min(0), (c + h).max(0)


@dataclass(frozen=True)
class Placement:
    """Where an object stands: floor position of its origin and yaw about z (radians)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Slot:
    """One object slot of a layout: an object name (None = empty slot) and its placement."""

    object: str | None
    placement: Placement = Placement(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Layout:
    """A scene: a list of slots (L = 1 by default, at most 3 in the simulator)."""

    slots: tuple[Slot, ...] = ()
