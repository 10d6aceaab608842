"""Compose the humanoid and L object slots into one MjModel with an explicit contact-pair list.

MJX has no broad phase: it evaluates every listed pair every physics step, so the
pair list is the main cost knob. Floor pairs cover every humanoid geom (cheap
plane tests); object pairs cover only the geoms likely to touch furniture, times
the boxes per slot (configurable in :class:`inferact.sim.config.EnvConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.mjcf import PhysicsOptions, check_model_structure, world_xml
from inferact.errors import InferactError
from inferact.sim.slots import MAX_SLOTS, PARK_DEPTH, TINY_HALF_SIZE

SLOT_RGBA = ("0.45 0.55 0.75 1", "0.75 0.55 0.45 1", "0.5 0.7 0.5 1")


def slot_box_name(slot: int, box: int) -> str:
    return f"slot{slot}_box{box}"


def slots_xml(num_slots: int, boxes_per_slot: int) -> str:
    """One mocap body per slot, each with ``boxes_per_slot`` parked placeholder boxes."""
    rows = []
    for s in range(num_slots):
        rows.append(f'    <body name="slot{s}" mocap="true" pos="0 0 {PARK_DEPTH:g}">')
        for b in range(boxes_per_slot):
            rows.append(
                f'      <geom name="{slot_box_name(s, b)}" type="box" size="{TINY_HALF_SIZE:g} {TINY_HALF_SIZE:g} {TINY_HALF_SIZE:g}" '
                f'pos="0 0 {PARK_DEPTH:g}" contype="0" conaffinity="0" rgba="{SLOT_RGBA[s % len(SLOT_RGBA)]}"/>'
            )
        rows.append("    </body>")
    return "\n".join(rows)


@dataclass(frozen=True)
class World:
    """The compiled model plus the index tables the environment needs."""

    model: mujoco.MjModel
    num_slots: int
    boxes_per_slot: int
    slot_geom_ids: np.ndarray  # (L, B) geom ids of the slot boxes
    slot_mocap_ids: np.ndarray  # (L,) mocap index of each slot body
    object_pair_geoms: tuple[str, ...]  # humanoid geoms paired with every slot box
    xml: str


def build_world(
    num_slots: int,
    boxes_per_slot: int,
    object_contact_geoms: tuple[str, ...],
    floor_contact_geoms: tuple[str, ...],
    options: PhysicsOptions,
) -> World:
    """Build the humanoid + slots model (contacts: humanoid vs floor, humanoid vs slot boxes)."""
    if not 0 <= num_slots <= MAX_SLOTS:
        raise InferactError(f"num_slots must be in 0..{MAX_SLOTS}, got {num_slots}")
    for g in (*object_contact_geoms, *floor_contact_geoms):
        if g not in sk.GEOM_NAMES:
            raise InferactError(f"unknown humanoid geom {g!r} in the contact pair set; choose from {list(sk.GEOM_NAMES)}")
    pairs = [(g, slot_box_name(s, b)) for s in range(num_slots) for b in range(boxes_per_slot) for g in object_contact_geoms]
    xml = world_xml(slots_xml(num_slots, boxes_per_slot), pairs, options, floor_geoms=tuple(floor_contact_geoms))
    model = mujoco.MjModel.from_xml_string(xml)
    check_model_structure(model)
    gid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    slot_geom_ids = np.array([[gid(slot_box_name(s, b)) for b in range(boxes_per_slot)] for s in range(num_slots)], np.int32).reshape(num_slots, boxes_per_slot)
    slot_mocap_ids = np.array(
        [model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"slot{s}")] for s in range(num_slots)], np.int32
    )
    return World(model, num_slots, boxes_per_slot, slot_geom_ids, slot_mocap_ids, tuple(object_contact_geoms), xml)
