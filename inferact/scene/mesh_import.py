"""Import a furniture mesh (OBJ, GLB or URDF) as a catalogue object with a box-union collision proxy.

Pipeline: load the triangles (URDF visuals with their origins and scales), move them
into the project frame (floor at the lowest point, footprint centred, front towards
+y), voxelize them solid (surface voxels plus per-slice hole filling, which works for
the non-watertight meshes 3D-FUTURE ships), greedily fit at most ``max_boxes``
axis-aligned boxes that maximise voxel IoU, polish the box faces on the fine grid,
and finally snap the top of the box under the seat to the mesh's support height
(measured by downward ray casts), because the simulator rests the pelvis on it.

Only numpy/scipy are used for ray casts and voxels (no rtree / embree needed).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from inferact.errors import InferactError
from inferact.scene.types import CATEGORIES, MAX_BOXES, Box, ObjectSpec

MESH_SUFFIXES = (".obj", ".glb", ".urdf")
DEFAULT_PITCH = 0.02
SUPPORT_MAX_HEIGHT = 1.0
"""Rays for the support height start here: seats, mattresses and table tops lie below."""
AUTO_FILL_MIN_IOU = 0.65
"""With ``fill="auto"``, a proxy below this IoU against the faithful fill is refitted against the height-field fill."""
POOR_FIT_IOU = 0.5
"""A proxy whose volume IoU is below this is reported as a poor fit (and, for ``up_axis="auto"``, the other axis is tried)."""
SUPPORT_MISMATCH_M = 0.05
"""A proxy whose support height differs from the mesh's by more than this is reported as a poor fit."""
Y_UP_TO_Z_UP = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
"""(x, y, z) -> (-x, z, y): y-up becomes z-up and the glTF front (+z) faces +y."""
_FIT_CELLS = 24
"""The greedy box search runs on a grid of at most this many cells per axis."""


@dataclass(frozen=True)
class ImportResult:
    """An imported object and how well its proxy matches the mesh."""

    spec: ObjectSpec
    """The catalogue entry (boxes in the project frame, render mesh via ``mesh_factory``)."""
    support_height_mesh: float
    """Support height measured on the mesh by downward ray casts (metres)."""
    support_height_proxy: float
    """The same measurement on the box proxy."""
    iou: float
    """Volume IoU between the proxy and the solid-filled mesh, on the voxel grid."""
    transform: np.ndarray
    """4x4 matrix taking the source file's coordinates to the project frame."""
    voxel_pitch: float
    """Edge of the voxels used for IoU (metres)."""
    fill: str = "solid"
    """Which solid the IoU refers to: "solid" (closed outlines filled) or "heightfield" (also filled down to the floor)."""
    up_axis: str = "z"
    """The source file's up axis as used ("z" or "y")."""
    warnings: tuple[str, ...] = ()
    """Problems worth a line: a guessed up axis, a poor proxy fit."""

    @property
    def n_boxes(self) -> int:
        return len(self.spec.boxes)


# ----------------------------------------------------------------------------- loading


def _load_trimesh(path: Path):
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False, skip_materials=True)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise InferactError(f"cannot read mesh {path}: {type(exc).__name__}: {exc}; check the file is a valid mesh") from None
    faces = getattr(loaded, "faces", None)
    if faces is None or len(faces) == 0:
        raise InferactError(f"mesh {path} contains no triangles; export it again with faces")
    verts = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.all(np.isfinite(verts)):
        raise InferactError(f"mesh {path} has non-finite vertex coordinates; repair the file")
    return loaded


def _rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _floats(text: str | None, n: int, default: float, what: str, path: Path) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError:
        raise InferactError(f"URDF {path}: {what}={text!r} is not {n} numbers; fix the attribute") from None
    if len(vals) == 1 and n == 3 and what == "scale":
        vals = vals * 3
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InferactError(f"URDF {path}: {what}={text!r} is not {n} finite numbers; fix the attribute")
    return vals


def _origin_matrix(elem, path: Path) -> np.ndarray:
    m = np.eye(4)
    origin = elem.find("origin") if elem is not None else None
    if origin is not None:
        m[:3, :3] = _rpy_matrix(_floats(origin.get("rpy"), 3, 0.0, "rpy", path))
        m[:3, 3] = _floats(origin.get("xyz"), 3, 0.0, "xyz", path)
    return m


def resolve_urdf_mesh(urdf: Path, filename: str) -> Path:
    """Find a URDF mesh reference: as written (relative to the URDF), else by file name beside the URDF.

    The fallback covers packages whose URDF points into a source tree layout
    (e.g. ``../mesh/sofa/sit.obj``) while the meshes were shipped next to it.
    """
    name = filename.removeprefix("file://")
    if name.startswith("package://"):
        name = name.removeprefix("package://").split("/", 1)[-1]
    direct = (urdf.parent / name).resolve()
    if direct.is_file():
        return direct
    beside = urdf.parent / Path(name).name
    if beside.is_file():
        return beside.resolve()
    raise InferactError(f"URDF {urdf} references missing mesh {filename!r} (looked at {direct} and {beside}); add the file or fix the path")


def _urdf_link_transforms(root, path: Path) -> dict[str, np.ndarray]:
    """World transform of every link from the joints' origins (joints at their zero position)."""
    links = [l.get("name") for l in root.findall("link")]
    joints = []
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise InferactError(f"URDF {path}: joint {j.get('name')!r} lacks <parent> or <child>; fix the joint")
        joints.append((parent.get("link"), child.get("link"), _origin_matrix(j, path)))
    children = {c for _, c, _ in joints}
    world = {name: np.eye(4) for name in links if name not in children}
    pending = list(joints)
    while pending:
        progressed = False
        for item in list(pending):
            parent, child, m = item
            if parent in world:
                world[child] = world[parent] @ m
                pending.remove(item)
                progressed = True
        if not progressed:
            raise InferactError(f"URDF {path}: joints form a loop or name unknown links; fix the kinematic tree")
    return world


def urdf_mesh_references(path: Path) -> list[Path]:
    """Every mesh file a URDF's visuals and collisions name (resolved; missing ones raise)."""
    root = _parse_urdf(path)
    refs = []
    for mesh in root.iter("mesh"):
        refs.append(resolve_urdf_mesh(path, mesh.get("filename", "")))
    return refs


def _parse_urdf(path: Path):
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InferactError(f"cannot parse URDF {path}: {exc}; check the XML") from None
    if root.tag != "robot":
        raise InferactError(f"URDF {path} has root <{root.tag}>, expected <robot>; check the file")
    return root


def _urdf_triangles(path: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, faces) of every visual of a URDF in the URDF's base frame.

    Uses the visuals (what the user sees); links without visuals fall back to collisions.
    """
    import trimesh

    root = _parse_urdf(path)
    link_world = _urdf_link_transforms(root, path)
    parts = []
    for link in root.findall("link"):
        elems = link.findall("visual") or link.findall("collision")
        for elem in elems:
            geom = elem.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            shape = geom[0]
            local = _origin_matrix(elem, path)
            if shape.tag == "mesh":
                mesh = _load_trimesh(resolve_urdf_mesh(path, shape.get("filename", "")))
                scale = np.array(_floats(shape.get("scale"), 3, 1.0, "scale", path))
                verts, faces = np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces)
            elif shape.tag == "box":
                m = trimesh.creation.box(extents=_floats(shape.get("size"), 3, 1.0, "size", path))
                verts, faces = np.asarray(m.vertices), np.asarray(m.faces)
            elif shape.tag == "cylinder":
                radius = _floats(shape.get("radius"), 1, 0.0, "radius", path)[0]
                length = _floats(shape.get("length"), 1, 0.0, "length", path)[0]
                m = trimesh.creation.cylinder(radius=radius, height=length, sections=24)
                verts, faces = np.asarray(m.vertices), np.asarray(m.faces)
            elif shape.tag == "sphere":
                m = trimesh.creation.icosphere(2, radius=_floats(shape.get("radius"), 1, 0.0, "radius", path)[0])
                verts, faces = np.asarray(m.vertices), np.asarray(m.faces)
            else:
                raise InferactError(f"URDF {path}: unsupported geometry <{shape.tag}>; use mesh, box, cylinder or sphere")
            m4 = link_world.get(link.get("name"), np.eye(4)) @ local
            parts.append((verts @ m4[:3, :3].T + m4[:3, 3], faces))
    if not parts:
        raise InferactError(f"URDF {path} has no visual or collision geometry; add a <visual> with a mesh")
    return parts


def load_source_mesh(path: str | Path, up_axis: str = "auto"):
    """The input as one ``trimesh.Trimesh`` in z-up source coordinates (URDF base frame, or file frame).

    ``up_axis``: "auto" (GLB is y-up by the glTF spec, OBJ and URDF z-up), "z" or "y".
    A y-up input is turned to z-up with its glTF front (+z) towards +y.
    """
    import trimesh

    path = Path(path)
    if not path.exists():
        raise InferactError(f"mesh file {path} does not exist; check the path")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InferactError(f"unsupported mesh type {suffix or '(none)'} for {path}; use one of {', '.join(MESH_SUFFIXES)}")
    if up_axis not in ("auto", "z", "y"):
        raise InferactError(f"up axis {up_axis!r} is not one of auto, z, y")
    if suffix == ".urdf":
        parts = _urdf_triangles(path)
        offsets = np.cumsum([0] + [len(v) for v, _ in parts])
        verts = np.concatenate([v for v, _ in parts])
        faces = np.concatenate([f + o for (_, f), o in zip(parts, offsets)])
        mesh = trimesh.Trimesh(verts, faces, process=False)
    else:
        mesh = _load_trimesh(path)
    if up_axis == "y" or (up_axis == "auto" and suffix == ".glb"):
        # (x, y, z) -> (-x, z, y): y-up becomes z-up and the glTF front (+z) faces +y.
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices) @ Y_UP_TO_Z_UP.T, np.asarray(mesh.faces), process=False)
    return mesh


def read_sit_config(path: Path) -> dict:
    """3D-FUTURE/InterScene ``config.yaml`` next to the mesh (or its parent folder); {} if none."""
    for folder in (path.parent, path.parent.parent):
        cfg = folder / "config.yaml"
        if cfg.is_file():
            import yaml

            try:
                data = yaml.safe_load(cfg.read_text())
            except Exception as exc:
                raise InferactError(f"cannot parse {cfg}: {exc}; fix the YAML") from None
            return data if isinstance(data, dict) else {}
    return {}


def guess_category(path: Path, config: dict) -> str:
    """Category from config.yaml (``category``), else from the file and folder names, else chair for sit configs."""
    cat = str(config.get("category", "")).lower()
    if cat in CATEGORIES:
        return cat
    text = " ".join(p.lower() for p in (path.stem, path.parent.name, path.parent.parent.name))
    for cat in ("stool", "sofa", "bed", "table", "chair"):
        if cat in text:
            return cat
    if "couch" in text:
        return "sofa"
    if "tarSitPos" in config:
        return "chair"
    return "other"


# ----------------------------------------------------------------------------- ray casts


def downward_hits(triangles: np.ndarray, points_xy: np.ndarray, z_start: float) -> np.ndarray:
    """First hit height of vertical rays cast down from ``z_start`` at ``points_xy`` (N, 2); NaN on a miss."""
    tri = np.asarray(triangles, dtype=np.float64)
    pts = np.asarray(points_xy, dtype=np.float64)
    best = np.full(len(pts), -np.inf)
    lo, hi = tri[:, :, :2].min(1), tri[:, :, :2].max(1)
    keep = (tri[:, :, 2].min(1) <= z_start) & (hi[:, 0] >= pts[:, 0].min()) & (lo[:, 0] <= pts[:, 0].max())
    keep &= (hi[:, 1] >= pts[:, 1].min()) & (lo[:, 1] <= pts[:, 1].max())
    tri = tri[keep]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(det) > 1e-14
    a, b, c, det = a[ok], b[ok], c[ok], det[ok]
    for start in range(0, len(a), 4096):
        sl = slice(start, start + 4096)
        dx = pts[:, None, 0] - a[None, sl, 0]
        dy = pts[:, None, 1] - a[None, sl, 1]
        u = (dx * (c[None, sl, 1] - a[None, sl, 1]) - dy * (c[None, sl, 0] - a[None, sl, 0])) / det[None, sl]
        v = (dy * (b[None, sl, 0] - a[None, sl, 0]) - dx * (b[None, sl, 1] - a[None, sl, 1])) / det[None, sl]
        inside = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
        z = a[None, sl, 2] + u * (b[None, sl, 2] - a[None, sl, 2]) + v * (c[None, sl, 2] - a[None, sl, 2])
        z = np.where(inside & (z <= z_start), z, -np.inf)
        best = np.maximum(best, z.max(1))
    return np.where(np.isfinite(best), best, np.nan)


def box_downward_hits(boxes: tuple[Box, ...], points_xy: np.ndarray, z_start: float) -> np.ndarray:
    """First hit height of vertical rays from ``z_start`` against a box union; NaN on a miss."""
    pts = np.asarray(points_xy, dtype=np.float64)
    c = np.array([b.center for b in boxes])
    h = np.array([b.half_size for b in boxes])
    inside = np.all(np.abs(pts[:, None, :] - c[None, :, :2]) <= h[None, :, :2] + 1e-12, axis=-1)
    top, bottom = c[:, 2] + h[:, 2], c[:, 2] - h[:, 2]
    # A ray starting inside a box hits at its start height.
    z = np.where(inside & (bottom[None] <= z_start), np.minimum(top, z_start)[None], -np.inf)
    best = z.max(1)
    return np.where(np.isfinite(best), best, np.nan)


def dominant_height(hits: np.ndarray, bin_size: float = 0.01) -> float:
    """The most common hit height (1 cm bins, 3-bin window), refined as the median of the hits in the window."""
    h = hits[np.isfinite(hits)]
    if len(h) == 0:
        return float("nan")
    idx = np.floor(h / bin_size).astype(int)
    lo = idx.min()
    counts = np.bincount(idx - lo)
    window = counts + np.r_[counts[1:], 0] + np.r_[0, counts[:-1]]
    # Ties go to the higher surface: a seat beats the floor-level frame under it.
    peak = len(window) - 1 - int(np.argmax(window[::-1]))
    sel = np.abs(idx - lo - peak) <= 1
    return float(np.median(h[sel]))


def support_rays(footprint_lo: np.ndarray, footprint_hi: np.ndarray, center_xy=None, n: int = 11) -> np.ndarray:
    """Ray origins (N, 2): a grid over the middle half of the footprint, or a 10 cm disk around ``center_xy``."""
    if center_xy is not None:
        g = np.linspace(-0.1, 0.1, n)
        gx, gy = np.meshgrid(g, g, indexing="ij")
        disk = np.stack([gx.ravel(), gy.ravel()], 1)
        disk = disk[np.hypot(disk[:, 0], disk[:, 1]) <= 0.1 + 1e-9]
        return disk + np.asarray(center_xy, dtype=np.float64)
    mid, half = (footprint_lo + footprint_hi) / 2, (footprint_hi - footprint_lo) / 4
    gx, gy = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    return np.stack([mid[0] + gx.ravel() * half[0], mid[1] + gy.ravel() * half[1]], 1)


# ----------------------------------------------------------------------------- voxels


@dataclass(frozen=True)
class VoxelGrid:
    """A boolean occupancy grid: voxel (i, j, k) spans origin + pitch * [i, i + 1) x ..."""

    occupied: np.ndarray
    origin: np.ndarray
    pitch: float


def _surface_points(triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Points on every triangle at most ``spacing`` apart (barycentric grids, grouped by subdivision count)."""
    edges = np.linalg.norm(triangles[:, [1, 2, 0]] - triangles, axis=-1).max(1)
    n_sub = np.maximum(1, np.ceil(edges / spacing).astype(int))
    out = [triangles.mean(1)]
    for n in np.unique(n_sub):
        tri = triangles[n_sub == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        m = (i + j) <= n
        u, v = i[m] / n, j[m] / n
        w = np.stack([1 - u - v, u, v], 1)  # (P, 3)
        out.append(np.einsum("pk,tkd->tpd", w, tri).reshape(-1, 3))
    return np.concatenate(out)


def voxelize_solid(triangles: np.ndarray, pitch: float = DEFAULT_PITCH) -> VoxelGrid:
    """Solid voxels of a possibly non-watertight triangle soup.

    Surface voxels come from dense surface samples; the interior is filled slice by
    slice (each horizontal slice's closed outlines are filled), which closes legs,
    slabs and cushions even when the mesh has holes or missing caps, without
    flooding the empty space under a seat.
    """
    lo = triangles.reshape(-1, 3).min(0) - pitch
    hi = triangles.reshape(-1, 3).max(0) + pitch
    shape = np.maximum(1, np.ceil((hi - lo) / pitch).astype(int))
    pts = _surface_points(triangles, pitch / 2)
    idx = np.clip(np.floor((pts - lo) / pitch).astype(int), 0, shape - 1)
    occ = np.zeros(shape, dtype=bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    for k in range(shape[2]):
        if occ[:, :, k].any():
            occ[:, :, k] = ndimage.binary_fill_holes(occ[:, :, k])
    return VoxelGrid(occ, lo, pitch)


def heightfield_fill(occupied: np.ndarray) -> np.ndarray:
    """Fill every column from the floor up to its highest occupied voxel (solid under every upward surface)."""
    return np.flip(np.logical_or.accumulate(np.flip(occupied, 2), 2), 2)


def boxes_occupancy(boxes: tuple[Box, ...], grid: VoxelGrid) -> np.ndarray:
    """Voxels of ``grid`` whose centres lie inside the box union."""
    shape = grid.occupied.shape
    centers = [grid.origin[a] + grid.pitch * (np.arange(shape[a]) + 0.5) for a in range(3)]
    out = np.zeros(shape, dtype=bool)
    for b in boxes:
        sel = [np.abs(centers[a] - b.center[a]) <= b.half_size[a] + 1e-9 for a in range(3)]
        out |= sel[0][:, None, None] & sel[1][None, :, None] & sel[2][None, None, :]
    return out


def voxel_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


# ----------------------------------------------------------------------------- box fitting


def _max_sum_box(w: np.ndarray) -> tuple[float, tuple[int, int, int, int, int, int]]:
    """The axis-aligned sub-box of ``w`` with the largest sum: (sum, (x0, x1, y0, y1, z0, z1)) inclusive."""
    nx, ny, nz = w.shape
    p = np.zeros((nx + 1, ny + 1, nz), dtype=np.float32)
    p[1:, 1:] = w.cumsum(0).cumsum(1)
    best, arg = -np.inf, None
    iy0, iy1 = np.triu_indices(ny)
    for x0 in range(nx):
        sx = p[x0 + 1 :] - p[x0]  # (nx - x0, ny + 1, nz): sums over x in [x0, x1]
        col = sx[:, iy1 + 1] - sx[:, iy0]  # (nx - x0, pairs, nz)
        csum = np.zeros(col.shape[:2] + (nz + 1,), dtype=np.float32)
        np.cumsum(col, axis=-1, out=csum[..., 1:])
        gain = csum[..., 1:] - np.minimum.accumulate(csum[..., :-1], axis=-1)
        flat = int(np.argmax(gain))
        if gain.flat[flat] > best:
            best = float(gain.flat[flat])
            i1, pair, z1 = np.unravel_index(flat, gain.shape)
            z0 = int(np.argmin(csum[i1, pair, : z1 + 1]))
            arg = (x0, x0 + int(i1), int(iy0[pair]), int(iy1[pair]), z0, int(z1))
    return best, arg


def _coarse_fraction(occ: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Occupied fraction of a coarse grid with ``cells`` per axis, and each axis' fine->coarse edges."""
    edges = [np.round(np.linspace(0, occ.shape[a], cells[a] + 1)).astype(int) for a in range(3)]
    frac = np.add.reduceat(occ.astype(np.float64), edges[0][:-1], 0)
    frac = np.add.reduceat(frac, edges[1][:-1], 1)
    frac = np.add.reduceat(frac, edges[2][:-1], 2)
    size = np.diff(edges[0])[:, None, None] * np.diff(edges[1])[None, :, None] * np.diff(edges[2])[None, None, :]
    return frac / size, edges


def _polish(occ: np.ndarray, boxes: list[list[int]], passes: int = 4) -> None:
    """Move box faces one fine voxel at a time while the IoU improves (boxes: [lo0, hi0, lo1, hi1, lo2, hi2], half-open)."""
    count = np.zeros(occ.shape, dtype=np.int32)
    for b in boxes:
        count[b[0] : b[1], b[2] : b[3], b[4] : b[5]] += 1
    inter = int(np.count_nonzero(occ & (count > 0)))
    union = int(np.count_nonzero(occ | (count > 0)))

    def slab(b, axis, index):
        sl = [slice(b[0], b[1]), slice(b[2], b[3]), slice(b[4], b[5])]
        sl[axis] = slice(index, index + 1)
        return tuple(sl)

    for _ in range(passes):
        improved = False
        for b in boxes:
            for axis in range(3):
                for side in (0, 1):
                    k = 2 * axis + side
                    for grow in (True, False):
                        while True:
                            if grow:
                                index = b[k] - 1 if side == 0 else b[k]
                                if index < 0 or index >= occ.shape[axis]:
                                    break
                            else:
                                if b[2 * axis + 1] - b[2 * axis] <= 1:
                                    break
                                index = b[k] if side == 0 else b[k] - 1
                            sl = slab(b, axis, index)
                            c, o = count[sl], occ[sl]
                            if grow:
                                fresh = c == 0
                                di, du = int(np.count_nonzero(fresh & o)), int(np.count_nonzero(fresh & ~o))
                            else:
                                lost = c == 1
                                di, du = -int(np.count_nonzero(lost & o)), -int(np.count_nonzero(lost & ~o))
                            if (inter + di) * union <= inter * (union + du):
                                break
                            inter, union = inter + di, union + du
                            count[sl] += 1 if grow else -1
                            b[k] += (-1 if side == 0 else 1) * (1 if grow else -1)
                            improved = True
        if not improved:
            break


def fit_boxes(grid: VoxelGrid, max_boxes: int = MAX_BOXES) -> list[list[int]]:
    """Greedy box union on ``grid`` maximising voxel IoU; boxes as half-open fine voxel index ranges."""
    occ = grid.occupied
    cells = np.minimum(occ.shape, _FIT_CELLS)
    frac, edges = _coarse_fraction(occ, cells)
    covered = np.zeros(frac.shape, dtype=bool)
    boxes: list[list[int]] = []
    # Dinkelbach-style weight: a cell pays off when its solid fraction beats t / (1 + t).
    t = 0.8
    for _ in range(max_boxes):
        w = np.where(covered, 0.0, frac - t * (1.0 - frac))
        gain, arg = _max_sum_box(w)
        if arg is None or gain <= 1e-9:
            break
        x0, x1, y0, y1, z0, z1 = arg
        covered[x0 : x1 + 1, y0 : y1 + 1, z0 : z1 + 1] = True
        boxes.append([edges[0][x0], edges[0][x1 + 1], edges[1][y0], edges[1][y1 + 1], edges[2][z0], edges[2][z1 + 1]])
    _polish(occ, boxes)
    return boxes


def _inside(a: Box, b: Box, tol: float = 1e-6) -> bool:
    ca, ha, cb, hb = (np.asarray(v) for v in (a.center, a.half_size, b.center, b.half_size))
    return bool(np.all(ca - ha >= cb - hb - tol) and np.all(ca + ha <= cb + hb + tol))


def drop_redundant_boxes(boxes: list[Box], grid: VoxelGrid) -> list[Box]:
    """Drop boxes that add nothing: lying inside another box, or whose removal does not lower the voxel IoU.

    Small boxes the greedy fit adds to catch voxels overhanging the surface end up inside the
    main box once clipped to the mesh's bounds (a cube would otherwise come out as 4 boxes).
    """
    kept = list(boxes)
    for b in reversed(list(boxes)):
        if len(kept) < 2:
            break
        rest = [k for k in kept if k is not b]
        if any(_inside(b, k) for k in rest) or \
                voxel_iou(grid.occupied, boxes_occupancy(tuple(rest), grid)) >= voxel_iou(grid.occupied, boxes_occupancy(tuple(kept), grid)) - 1e-12:
            kept = rest
    return kept


def _index_box_to_box(b: list[int], grid: VoxelGrid) -> Box:
    lo = grid.origin + grid.pitch * np.array(b[0::2], dtype=np.float64)
    hi = grid.origin + grid.pitch * np.array(b[1::2], dtype=np.float64)
    return Box(tuple(float(v) for v in (lo + hi) / 2), tuple(float(v) for v in (hi - lo) / 2))


def clip_boxes(boxes: list[Box], lo: np.ndarray, hi: np.ndarray) -> list[Box]:
    """Intersect every box with the axis-aligned bounds [lo, hi]; boxes left empty are dropped."""
    out = []
    for b in boxes:
        c, h = np.array(b.center), np.array(b.half_size)
        blo, bhi = np.maximum(c - h, lo), np.minimum(c + h, hi)
        if np.all(bhi - blo > 1e-6):
            out.append(Box(tuple(float(v) for v in (blo + bhi) / 2), tuple(float(v) for v in (bhi - blo) / 2)))
    return out


def snap_support(boxes: list[Box], rays: np.ndarray, height: float, z_start: float) -> list[Box]:
    """Make the box under the seat rays end exactly at ``height`` and trim boxes poking just above it.

    The box most often hit first by the rays becomes the seat; other boxes whose tops
    lie between the seat and 5 cm above it over the seat rays are lowered (a cushion
    bump in the proxy would lift the pelvis off the measured seat).
    """
    boxes = list(boxes)
    if not boxes or not math.isfinite(height):
        return boxes
    c = np.array([b.center for b in boxes])
    h = np.array([b.half_size for b in boxes])
    inside = np.all(np.abs(rays[:, None, :] - c[None, :, :2]) <= h[None, :, :2], axis=-1)
    top = c[:, 2] + h[:, 2]
    hit_top = np.where(inside & (c[None, :, 2] - h[None, :, 2] <= z_start), top[None], -np.inf)
    first = np.argmax(hit_top, axis=1)[np.isfinite(hit_top.max(1))]
    if len(first) == 0:
        return boxes
    seat = int(np.bincount(first).argmax())
    over_seat = inside[:, seat]

    def with_top(b: Box, new_top: float) -> Box:
        bottom = b.center[2] - b.half_size[2]
        bottom = min(bottom, new_top - 0.01)
        return Box((b.center[0], b.center[1], (bottom + new_top) / 2), (b.half_size[0], b.half_size[1], (new_top - bottom) / 2))

    boxes[seat] = with_top(boxes[seat], height)
    for j, b in enumerate(boxes):
        if j == seat or not np.any(inside[:, j] & over_seat):
            continue
        bottom, tj = b.center[2] - b.half_size[2], b.center[2] + b.half_size[2]
        if height < tj <= height + 0.05 and bottom < height:
            boxes[j] = with_top(b, height)
    return boxes


# ----------------------------------------------------------------------------- orientation


def _back_is_at_plus_y(verts: np.ndarray, support: float) -> bool:
    """True when most geometry well above the seat (the backrest) sits in the +y half."""
    above = verts[verts[:, 2] > support + 0.15]
    if len(above) < 3:
        return False
    mid = (verts[:, 1].min() + verts[:, 1].max()) / 2
    return np.count_nonzero(above[:, 1] > mid) > 0.6 * len(above)


def fit_problems(result: ImportResult) -> list[str]:
    """Why a proxy fits its mesh poorly ([] when it fits): a low IoU, or support heights that disagree."""
    problems = []
    if result.iou < POOR_FIT_IOU:
        problems.append(f"volume IoU {result.iou:.2f} is below {POOR_FIT_IOU}")
    gap = abs(result.support_height_mesh - result.support_height_proxy)
    if gap > SUPPORT_MISMATCH_M:
        problems.append(f"support height {result.support_height_mesh:.3f} m on the mesh vs {result.support_height_proxy:.3f} m "
                        f"on the boxes (more than {SUPPORT_MISMATCH_M * 100:.0f} cm apart)")
    return problems


def import_mesh(
    path: str | Path,
    category: str | None = None,
    name: str | None = None,
    max_boxes: int = MAX_BOXES,
    pitch: float = DEFAULT_PITCH,
    up_axis: str = "auto",
    fill: str = "auto",
) -> ImportResult:
    """Turn an OBJ / GLB / URDF into a catalogue object with a box proxy; see the module docstring.

    ``up_axis="auto"``: GLB is y-up (glTF), URDF z-up; an OBJ (no convention: 3D-FUTURE ships
    y-up ones) is read z-up, and when that proxy fits poorly (:func:`fit_problems`) but the
    y-up reading fits, y-up is used. A poor final fit is reported in ``warnings``.
    """
    import dataclasses

    result = _import_oriented(path, category, name, max_boxes, pitch, up_axis, fill)
    warnings: list[str] = []
    if up_axis == "auto" and Path(path).suffix.lower() == ".obj" and fit_problems(result):
        other = _import_oriented(path, category, name, max_boxes, pitch, "y", fill)
        if not fit_problems(other):
            warnings.append(f"{Path(path).name} looks y-up (read z-up: {'; '.join(fit_problems(result))}); "
                            "imported it y-up, pass --up z to override")
            result = other
    problems = fit_problems(result)
    if problems:
        hint = " or --up y / --up z" if up_axis == "auto" else ""
        warnings.append(f"the box proxy of {Path(path).name} fits poorly ({'; '.join(problems)}); check the mesh's units and "
                        f"up axis{hint}, or raise --max-boxes")
    return dataclasses.replace(result, warnings=tuple(warnings))


def _import_oriented(
    path: str | Path,
    category: str | None,
    name: str | None,
    max_boxes: int,
    pitch: float,
    up_axis: str,
    fill: str,
) -> ImportResult:
    """:func:`import_mesh` with the up axis taken as given ("auto": the file type's convention).

    ``fill`` picks what "solid" means for the IoU target: "solid" fills closed outlines
    only (faithful: thin legs stay thin); "heightfield" also fills every column under
    the mesh down to the floor (thin-framed chairs become seat blocks plus a backrest
    wall, which 8 boxes can follow); "auto" uses "solid" and falls back to
    "heightfield" when the proxy's IoU would stay below ``AUTO_FILL_MIN_IOU``.
    """
    path = Path(path)
    if fill not in ("auto", "solid", "heightfield"):
        raise InferactError(f"fill {fill!r} is not one of auto, solid, heightfield")
    if category is not None and category not in CATEGORIES:
        raise InferactError(f"unknown category {category!r}; use one of {', '.join(CATEGORIES)}")
    if not 1 <= int(max_boxes) <= MAX_BOXES:
        raise InferactError(f"max_boxes={max_boxes} must be between 1 and {MAX_BOXES}")
    if not (0.005 <= pitch <= 0.1):
        raise InferactError(f"voxel pitch {pitch} m is outside 0.005..0.1; pick about 0.02")
    mesh = load_source_mesh(path, up_axis)
    config = read_sit_config(path) if path.suffix.lower() != ".glb" else {}
    category = category or guess_category(path, config)
    name = name or (path.parent.name if path.stem in ("asset", "mesh", "model") and path.parent.name != "geom" else path.stem)
    if path.stem == "mesh" and path.parent.name == "geom":
        name = path.parent.parent.name

    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    lo, hi = verts.min(0), verts.max(0)
    extent = hi - lo
    if np.any(extent[:2] < 1e-3) or extent[2] < 1e-3:
        raise InferactError(f"mesh {path} is flat or degenerate (extent {extent.round(4).tolist()} m); check units and faces")
    if extent.max() > 20.0:
        raise InferactError(f"mesh {path} is {extent.max():.1f} m across; it is probably in centimetres or millimetres, rescale it to metres")
    transform = np.eye(4)
    transform[:3, 3] = (-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2])
    sit_xy = None
    if "tarSitPos" in config:
        try:
            sit = np.asarray(config["tarSitPos"], dtype=np.float64)[:2]
            sit_xy = sit + transform[:2, 3]
        except (TypeError, ValueError):
            sit_xy = None
    verts = verts + transform[:3, 3]
    tris = verts[faces]
    flo, fhi = verts[:, :2].min(0), verts[:, :2].max(0)
    rays = support_rays(flo, fhi, sit_xy)
    support_mesh = dominant_height(downward_hits(tris, rays, SUPPORT_MAX_HEIGHT))

    facing = config.get("facing")
    flip = False
    if isinstance(facing, (list, tuple)) and len(facing) >= 2:
        flip = float(facing[1]) < -0.5
    elif category in ("chair", "sofa") and math.isfinite(support_mesh):
        flip = _back_is_at_plus_y(verts, support_mesh)
    if flip:  # yaw 180 deg so the front faces +y
        rot = np.diag([-1.0, -1.0, 1.0, 1.0])
        transform = rot @ transform
        verts = verts * (-1.0, -1.0, 1.0)
        tris = verts[faces]
        rays = -rays

    # Voxels overhang the surface by up to one pitch; the proxy never extends past the mesh's own bounds.
    mesh_lo, mesh_hi = verts.min(0), verts.max(0)
    grid = voxelize_solid(tris, pitch)
    if not grid.occupied.any():
        raise InferactError(f"mesh {path} produced no solid voxels; check it has faces and sensible units")
    fills = {"solid": ("solid",), "heightfield": ("heightfield",), "auto": ("solid", "heightfield")}[fill]
    for used_fill in fills:
        if used_fill == "heightfield":
            grid = VoxelGrid(heightfield_fill(grid.occupied), grid.origin, grid.pitch)
        boxes = clip_boxes([_index_box_to_box(b, grid) for b in fit_boxes(grid, max_boxes)], mesh_lo, mesh_hi)
        boxes = snap_support(boxes, rays, support_mesh, SUPPORT_MAX_HEIGHT)
        boxes = drop_redundant_boxes(boxes, grid)
        iou = voxel_iou(grid.occupied, boxes_occupancy(tuple(boxes), grid))
        if iou >= AUTO_FILL_MIN_IOU:
            break
    support_proxy = dominant_height(box_downward_hits(tuple(boxes), rays, SUPPORT_MAX_HEIGHT))
    if not math.isfinite(support_mesh):
        support_mesh = support_proxy = float(max(b.center[2] + b.half_size[2] for b in boxes))

    render = _transformed(mesh, transform)
    spec = ObjectSpec(
        name=name,
        category=category,
        boxes=tuple(boxes),
        support_height=float(support_mesh),
        mesh_factory=lambda: render.copy(),
        source=str(path),
        support_center=tuple(float(v) for v in np.median(rays, 0)),
    )
    # the stored transform applies to the file as load_source_mesh(path) reads it ("auto"): fold in the up-axis change
    is_glb = path.suffix.lower() == ".glb"
    used_up = "y" if up_axis == "y" or (up_axis == "auto" and is_glb) else "z"
    change = np.eye(4)
    if (used_up == "y") != is_glb:
        change[:3, :3] = Y_UP_TO_Z_UP  # an involution: the same matrix undoes it
    return ImportResult(spec, float(support_mesh), float(support_proxy), iou, transform @ change, pitch, used_fill, used_up)


def _transformed(mesh, transform: np.ndarray):
    import trimesh

    verts = np.asarray(mesh.vertices) @ transform[:3, :3].T + transform[:3, 3]
    return trimesh.Trimesh(verts, np.asarray(mesh.faces), process=False)
