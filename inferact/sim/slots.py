"""Object slots: the catalogue as device arrays and per-env slot geometry from (object id, x, y, yaw).

Design: every slot is one mocap body carrying a fixed number of box geoms. A
layout changes only (a) the mocap pose (``data.mocap_pos/quat``: placement x, y,
yaw) and (b) the boxes' ``geom_size``/``geom_pos`` (model fields batched per env
with ``vmap``). Nothing about the compiled program changes, so the layout
generator can give every env its own scene every episode without recompiling,
and one MjModel serves all layouts (one MjModel per layout would mean one
compile per layout). Unused boxes (objects with fewer boxes, empty slots) are
shrunk and parked far below the floor, where no humanoid geom can reach them.
"""

from __future__ import annotations

from typing import Sequence

import jax.numpy as jnp
import numpy as np
from flax import struct

from inferact.errors import InferactError
from inferact.scene.types import MAX_BOXES, Layout, ObjectSpec
from inferact.sim.math import quat_from_yaw

PARK_DEPTH = -10.0  # metres below the floor for unused boxes and empty slots
TINY_HALF_SIZE = 1e-3  # half extent of an unused box (boxes need a positive size)
MAX_SLOTS = 3


@struct.dataclass
class ObjectTable:
    """The env's object set O as arrays; object index i is ``names[i]``."""

    centers: jnp.ndarray  # (N, B, 3) box centres in the object frame (unused boxes parked)
    half_sizes: jnp.ndarray  # (N, B, 3) box half extents (unused boxes tiny)
    support_height: jnp.ndarray  # (N,)
    names: tuple[str, ...] = struct.field(pytree_node=False, default=())

    @property
    def num_objects(self) -> int:
        return len(self.names)

    @property
    def boxes_per_slot(self) -> int:
        return int(self.centers.shape[1])


def boxes_needed(objects: Sequence[ObjectSpec]) -> int:
    """Box geoms per slot: the largest proxy in the set (fewer boxes = fewer contact pairs = faster physics)."""
    return max([len(o.boxes) for o in objects] or [1])


def build_object_table(objects: Sequence[ObjectSpec], boxes_per_slot: int | None = None) -> ObjectTable:
    """Validate the object set and pack it; ``boxes_per_slot`` defaults to :func:`boxes_needed`."""
    objects = list(objects)
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise InferactError(f"object names must be unique, got {names}; rename the duplicates")
    b = boxes_needed(objects) if boxes_per_slot is None else int(boxes_per_slot)
    if not 1 <= b <= MAX_BOXES:
        raise InferactError(f"boxes per slot must be in 1..{MAX_BOXES}, got {b}")
    n = max(len(objects), 1)  # keep arrays non-empty so indexing compiles even with no objects
    centers = np.zeros((n, b, 3), np.float32)
    centers[..., 2] = PARK_DEPTH
    half = np.full((n, b, 3), TINY_HALF_SIZE, np.float32)
    support = np.zeros(n, np.float32)
    for i, o in enumerate(objects):
        if not 1 <= len(o.boxes) <= b:
            raise InferactError(f"object {o.name!r} has {len(o.boxes)} boxes; the simulator supports 1..{b} per object")
        for k, box in enumerate(o.boxes):
            c, h = np.asarray(box.center, float), np.asarray(box.half_size, float)
            if c.shape != (3,) or h.shape != (3,) or not (np.all(np.isfinite(c)) and np.all(h > 0)):
                raise InferactError(f"object {o.name!r} box {k}: need a finite centre and positive half sizes, got {box}")
            centers[i, k], half[i, k] = c, h
        support[i] = o.support_height
    return ObjectTable(jnp.asarray(centers), jnp.asarray(half), jnp.asarray(support), tuple(names))


def layout_arrays(layout: Layout | None, table: ObjectTable, num_slots: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated (ids (L,) int32, placements (L, 3) float32: x, y, yaw) for a layout; -1 marks an empty slot."""
    slots = tuple(layout.slots) if layout is not None else ()
    if len(slots) > num_slots:
        raise InferactError(f"the layout has {len(slots)} slots but the environment has {num_slots}; raise num_slots (max {MAX_SLOTS}) or drop slots")
    ids = np.full(num_slots, -1, np.int32)
    q = np.zeros((num_slots, 3), np.float32)
    for i, slot in enumerate(slots):
        p = slot.placement
        values = np.array([p.x, p.y, p.yaw], dtype=np.float64)
        if not np.all(np.isfinite(values)):
            raise InferactError(f"layout slot {i}: placement {values.tolist()} is not finite; give numbers for x, y and yaw")
        q[i] = values
        if slot.object is None:
            continue
        if slot.object not in table.names:
            raise InferactError(f"layout slot {i}: unknown object {slot.object!r}; choose one of {list(table.names)}")
        ids[i] = table.names.index(slot.object)
    return ids, q


def check_layout_values(ids, placements, table: ObjectTable, num_slots: int) -> None:
    """Host-side check of raw layout arrays (ids (..., L), placements (..., L, 3))."""
    ids, placements = np.asarray(ids), np.asarray(placements)
    if ids.shape[-1:] != (num_slots,) or placements.shape[-2:] != (num_slots, 3) or ids.shape[:-1] != placements.shape[:-2]:
        raise InferactError(f"layout arrays have shapes {ids.shape} and {placements.shape}; expected (..., {num_slots}) ids and (..., {num_slots}, 3) placements")
    if np.any(ids < -1) or np.any(ids >= table.num_objects):
        raise InferactError(f"layout object ids must be in -1..{table.num_objects - 1} (-1 = empty slot), got {np.unique(ids).tolist()}")
    if not np.all(np.isfinite(placements)):
        raise InferactError("layout placements contain NaN or infinite values; give finite x, y, yaw")


@struct.dataclass
class SlotGeometry:
    """Per-env values that realise a layout in the simulator."""

    box_pos: jnp.ndarray  # (L, B, 3) geom_pos of the slot boxes (body frame = object frame)
    box_size: jnp.ndarray  # (L, B, 3) geom_size (half extents)
    mocap_pos: jnp.ndarray  # (L, 3)
    mocap_quat: jnp.ndarray  # (L, 4)


def slot_geometry(table: ObjectTable, ids: jnp.ndarray, placements: jnp.ndarray) -> SlotGeometry:
    """Pure: the boxes and mocap poses for layout ``ids`` (L,), ``placements`` (L, 3)."""
    empty = ids < 0
    safe = jnp.maximum(ids, 0)
    box_pos = jnp.where(empty[:, None, None], jnp.array([0.0, 0.0, PARK_DEPTH]), table.centers[safe])
    box_size = jnp.where(empty[:, None, None], TINY_HALF_SIZE, table.half_sizes[safe])
    z = jnp.where(empty, PARK_DEPTH, 0.0)
    mocap_pos = jnp.stack([placements[:, 0], placements[:, 1], z], axis=-1)
    mocap_quat = quat_from_yaw(placements[:, 2])
    return SlotGeometry(box_pos, box_size, mocap_pos, mocap_quat)


def slot_features(ids: jnp.ndarray, placements: jnp.ndarray) -> jnp.ndarray:
    """Scene state s^E for the policy: L x [object index (float, -1 empty), x, y, yaw], flattened."""
    return jnp.concatenate([ids.astype(jnp.float32)[:, None], placements.astype(jnp.float32)], axis=-1).reshape(-1)
