"""The humanoid's motion as BVH (y-up, metres).

Hierarchy: the 15 bodies of :mod:`inferact.character.skeleton`, each body a BVH joint at its
offset from the parent (the pelvis the root, with position channels); leaves get an End Site
at their geom. Every joint has three rotation channels ``Xrotation Zrotation Yrotation``: a
body's hinges compose as Rx(a) Ry(b) Rz(c) in inferact's z-up frame, which in the y-up frame
of :data:`inferact.export.axes.ZUP_TO_YUP` is Rx(a) Rz(-b) Ry(c), so the channels hold the
hinge angles themselves (bodies with one or no hinge keep the others at 0). The root's
rotation is written as ``Xrotation Yrotation Zrotation`` Euler angles. Channel rotations
multiply in the order listed (the usual BVH reading).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.export.axes import ZUP_TO_YUP

JOINT_CHANNELS = ("Xrotation", "Zrotation", "Yrotation")
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


def _hinge_angles(qpos: np.ndarray) -> np.ndarray:
    """(T, 15, 3) angles (a, b, c) of each body's x, y, z hinges (0 where the body has none)."""
    out = np.zeros((len(qpos), sk.NUM_BODIES, 3))
    dof = 0
    for bi, body in enumerate(sk.BODIES):
        for joint in body.joints:
            axis = int(np.argmax(np.abs(joint.axis)))
            out[:, bi, axis] = qpos[:, 7 + dof] * np.sign(joint.axis[axis])
            dof += 1
    return out


def _end_site(body: sk.BodySpec) -> np.ndarray:
    """Where a leaf body ends: its geom's centre, or the far end of its capsule, or one radius below."""
    g = body.geoms[0]
    if g.fromto is not None:
        return np.asarray(g.fromto[3:], float)
    if any(g.pos):
        return np.asarray(g.pos, float)
    return np.array([0.0, 0.0, -g.size[0]])


def bvh_text(qpos: np.ndarray, fps: float) -> str:
    """The BVH file of qpos (T, 35) sampled at ``fps``."""
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != sk.QPOS_DIM or len(qpos) == 0:
        raise InferactError(f"BVH export needs qpos of shape (T, {sk.QPOS_DIM}), got {qpos.shape}")
    children = {i: [j for j, p in enumerate(sk.BODY_PARENTS) if p == i] for i in range(sk.NUM_BODIES)}
    lines = ["HIERARCHY"]

    def fmt(v) -> str:
        return " ".join(f"{x:.6f}" for x in v)

    def write(i: int, depth: int) -> None:
        pad = "  " * depth
        body = sk.BODIES[i]
        offset = np.zeros(3) if i == 0 else ZUP_TO_YUP @ sk.BODY_OFFSETS[i]
        lines.append(f"{pad}{'ROOT' if i == 0 else 'JOINT'} {body.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {fmt(offset)}")
        chans = ROOT_CHANNELS if i == 0 else JOINT_CHANNELS
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        for c in children[i]:
            write(c, depth + 1)
        if not children[i]:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET {fmt(ZUP_TO_YUP @ _end_site(body))}", pad + "  }"])
        lines.append(pad + "}")

    write(0, 0)
    rows = _motion_rows(qpos)
    lines += ["MOTION", f"Frames: {len(rows)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in rows]
    return "\n".join(lines) + "\n"


def _motion_rows(qpos: np.ndarray) -> np.ndarray:
    """One row per frame, channels in hierarchy (depth-first) order."""
    order = []

    def visit(i):
        order.append(i)
        for j, p in enumerate(sk.BODY_PARENTS):
            if p == i:
                visit(j)

    visit(0)
    root_rot = Rotation.from_quat(qpos[:, [4, 5, 6, 3]]).as_matrix()  # wxyz -> xyzw
    root_rot = ZUP_TO_YUP @ root_rot @ ZUP_TO_YUP.T
    root = np.concatenate([qpos[:, :3] @ ZUP_TO_YUP.T, Rotation.from_matrix(root_rot).as_euler("XYZ", degrees=True)], 1)
    angles = np.degrees(_hinge_angles(qpos))
    cols = [root]
    for i in order[1:]:
        a, b, c = angles[:, i, 0], angles[:, i, 1], angles[:, i, 2]
        cols.append(np.stack([a, -b, c], 1))  # Xrotation Zrotation Yrotation, see the module docstring
    return np.concatenate(cols, 1)


def write_bvh(path: str | Path, qpos: np.ndarray, fps: float) -> Path:
    """Write :func:`bvh_text` to ``path`` (temporary name, then renamed into place)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(bvh_text(qpos, fps))
    tmp.replace(path)
    return path
