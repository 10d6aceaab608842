"""A layout as a GLB scene (trimesh): one node per placed object, y-up as glTF wants.

Each object is its render mesh (the imported mesh for an object imported from a mesh file,
the catalogue's own mesh for a built-in one) or, when it has none, the union of its collision
boxes, in the object's frame; the node's transform places it (yaw about up, then the floor
position) and turns inferact's z-up into glTF's y-up (:data:`inferact.export.axes.ZUP_TO_YUP`).
Node names are ``slot<i>_<object>``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from inferact.errors import InferactError
from inferact.export.axes import ZUP_TO_YUP, homogeneous
from inferact.scene.types import Layout, ObjectSpec, Placement


def placement_matrix(p: Placement) -> np.ndarray:
    """4x4 object-to-world transform (z-up) of a placement."""
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:2, 3] = [p.x, p.y]
    return m


def object_mesh(spec: ObjectSpec):
    """The mesh an object is drawn with, in its own frame."""
    import trimesh

    if spec.mesh_factory is not None:
        mesh = spec.mesh_factory()
        if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
            return mesh
    parts = []
    for b in spec.boxes:
        box = trimesh.creation.box(extents=[2 * h for h in b.half_size])
        box.apply_translation(b.center)
        parts.append(box)
    return trimesh.util.concatenate(parts)


def layout_scene(layout: Layout, objects: Mapping[str, ObjectSpec]):
    """The :class:`trimesh.Scene` of a layout's placed objects."""
    import trimesh

    scene = trimesh.Scene()
    up = homogeneous(ZUP_TO_YUP)
    for i, slot in enumerate(layout.slots):
        if slot.object is None:
            continue
        if slot.object not in objects:
            raise InferactError(f"layout slot {i} names {slot.object!r}, which is not among the objects; "
                                "pass the catalogue it came from with --objects")
        name = f"slot{i}_{slot.object}"
        scene.add_geometry(object_mesh(objects[slot.object]), node_name=name, geom_name=name,
                           transform=up @ placement_matrix(slot.placement))
    return scene


def write_glb(path: str | Path, layout: Layout, objects: Mapping[str, ObjectSpec]) -> Path:
    """Write the layout's GLB to ``path`` (temporary name, then renamed into place)."""
    path = Path(path)
    data = layout_scene(layout, objects).export(file_type="glb")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return path
