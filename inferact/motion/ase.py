"""Read ASE/poselib ``SkeletonMotion`` ``.npy`` files and convert them to the humanoid's hinge angles.

The file is a pickled dict of numpy arrays (see ``../shared/data/README.md``):
local joint rotations as xyzw quaternions, the pelvis translation, and the
skeleton tree. We accept only the 15-body AMP/ASE humanoid this project models,
so the conversion to hinge angles is exact for the 3-DoF joints (three hinges
x, y, z = intrinsic XYZ Euler angles) and a best single-axis fit for elbows and
knees.
"""

from __future__ import annotations

import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion import rotations as rot

SKELETON_TOLERANCE_M = 1e-3  # local translations may differ from the model by at most 1 mm


@dataclass
class AseClip:
    """The arrays of one SkeletonMotion file, validated against the humanoid."""

    name: str
    fps: float
    """Frame rate of the file."""
    local_rotation: np.ndarray
    """(T, 15, 4) local joint rotations, xyzw, unit, sign-continuous over time."""
    root_translation: np.ndarray
    """(T, 3) pelvis position in metres, z up."""
    local_translation: np.ndarray
    """(15, 3) skeleton offsets of each body in its parent's frame (root entry unused)."""

    @property
    def num_frames(self) -> int:
        return int(self.root_translation.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps


def _arr(tree: dict, key: str, path: Path) -> np.ndarray:
    value = tree.get(key)
    if isinstance(value, dict) and "arr" in value:
        value = value["arr"]
    if not isinstance(value, np.ndarray):
        raise InferactError(f"{path}: entry {key!r} is missing or not an array; expected an ASE SkeletonMotion .npy")
    return value


def read_skeleton_motion(path: str | Path) -> AseClip:
    """Load and validate one SkeletonMotion ``.npy`` (skeleton, shapes, finiteness, fps)."""
    path = Path(path)
    if not path.is_file():
        raise InferactError(f"motion file {path} does not exist; check the path")
    try:
        raw = np.load(path, allow_pickle=True)
        data = raw.item() if isinstance(raw, np.ndarray) and raw.dtype == object and raw.shape == () else raw
    except (ValueError, OSError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, AttributeError, ImportError, IndexError, TypeError) as exc:
        raise InferactError(f"{path} is not a readable .npy file ({type(exc).__name__}); re-export it as an ASE SkeletonMotion") from None
    if not isinstance(data, dict) or "rotation" not in data or "skeleton_tree" not in data:
        raise InferactError(f"{path} is not an ASE SkeletonMotion (expected a pickled dict with 'rotation', 'root_translation', 'skeleton_tree', 'fps')")
    tree = data["skeleton_tree"]
    if not isinstance(tree, dict):
        raise InferactError(f"{path}: 'skeleton_tree' is not a dict; expected an ASE SkeletonMotion")
    if not bool(data.get("is_local", True)):
        raise InferactError(f"{path} stores global rotations; re-export it with local rotations (is_local=True)")

    names = tuple(str(n) for n in tree.get("node_names", ()))
    parents = tuple(int(p) for p in np.asarray(_arr(tree, "parent_indices", path)).ravel())
    offsets = np.asarray(_arr(tree, "local_translation", path), dtype=np.float64)
    if names != sk.BODY_NAMES or parents != sk.BODY_PARENTS or offsets.shape != (sk.NUM_BODIES, 3):
        raise InferactError(
            f"{path} has a different skeleton ({len(names)} bodies) from the 15-body AMP humanoid; retarget it to that skeleton first"
        )
    err = np.abs(offsets[1:] - sk.BODY_OFFSETS[1:]).max()
    if not err <= SKELETON_TOLERANCE_M:
        bad = sk.BODY_NAMES[1 + int(np.argmax(np.abs(offsets[1:] - sk.BODY_OFFSETS[1:]).max(axis=1)))]
        raise InferactError(
            f"{path} has a different skeleton: {bad} is offset {err * 1000:.1f} mm from the humanoid's; retarget it to the AMP humanoid first"
        )

    rotation = np.asarray(_arr(data, "rotation", path), dtype=np.float64)
    root = np.asarray(_arr(data, "root_translation", path), dtype=np.float64)
    T = root.shape[0] if root.ndim == 2 else -1
    if rotation.shape != (T, sk.NUM_BODIES, 4) or root.shape != (T, 3) or T < 1:
        raise InferactError(f"{path}: rotation {rotation.shape} / root_translation {root.shape} do not match (T, 15, 4) / (T, 3)")
    if not (np.all(np.isfinite(rotation)) and np.all(np.isfinite(root))):
        raise InferactError(f"{path} contains NaN or infinite values; fix or re-export the clip")
    norms = np.linalg.norm(rotation, axis=-1)
    if np.any(norms < 1e-6):
        raise InferactError(f"{path} has zero-length rotation quaternions; fix or re-export the clip")
    try:
        fps = float(data.get("fps"))
    except (TypeError, ValueError):
        raise InferactError(f"{path}: 'fps' is missing or not a number") from None
    if not (np.isfinite(fps) and fps > 0):
        raise InferactError(f"{path}: fps must be > 0, got {fps}")
    return AseClip(
        name=path.stem,
        fps=fps,
        local_rotation=rot.make_continuous(rotation / norms[..., None]),
        root_translation=root,
        local_translation=offsets,
    )


@dataclass
class HingeConversion:
    """Hinge angles from local rotations, and how many frames leave the joint ranges."""

    dof: np.ndarray
    """(T, 28) hinge angles in model order, radians, continuous over time."""
    out_of_range_frames: int
    """Number of frames where at least one exact angle is outside its joint range."""
    max_violation: float
    """Largest range violation of the exact angles (radians)."""
    worst_dof: str
    """Name of the hinge with the largest violation ("" when none)."""
    exact: np.ndarray
    """(T, 28) the exact angles before any fit or clip (the file's own pose: its FK defines the floor)."""
    clipped: bool
    """True when out-of-range angles were fitted or clipped to the ranges (then FK no longer matches the file exactly)."""


def _choose_euler_branch(first: np.ndarray, second: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Pick, per frame, one of two exact XYZ decompositions (T, 3) by Viterbi: stay continuous, prefer in-range.

    Cost = angular step from the previous frame + a strong penalty for leaving the joint range.
    """
    cands = np.stack([first, second], 1)  # (T, 2, 3)
    viol = np.maximum(low - cands, 0) + np.maximum(cands - high, 0)
    unary = 0.5 * viol.sum(-1)  # (T, 2)
    T = len(cands)
    cost = unary[0].copy()
    back = np.zeros((T, 2), dtype=np.int64)
    for t in range(1, T):
        step = np.abs(rot.wrap_angle(cands[t][None, :, :] - cands[t - 1][:, None, :])).sum(-1)  # (prev, cur)
        total = cost[:, None] + step
        back[t] = np.argmin(total, axis=0)
        cost = total.min(axis=0) + unary[t]
    choice = np.empty(T, dtype=np.int64)
    choice[-1] = int(np.argmin(cost))
    for t in range(T - 1, 0, -1):
        choice[t - 1] = back[t, choice[t]]
    return cands[np.arange(T), choice]


def _unwrap_around_range(angles: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Unwrap (T, k) over time, but keep each angle within pi of its range centre.

    Plain unwrapping lets a track wind by 2 pi near gimbal lock and then sit a full
    turn outside its range for the rest of the clip. Wrapping into the window
    [centre - pi, centre + pi] keeps every in-range angle untouched; a 2 pi jump
    (the same pose) can only happen at the antipode of the range centre, i.e. far
    outside the range.
    """
    centre = (low + high) / 2
    return centre + rot.wrap_angle(np.unwrap(angles, axis=0) - centre)


RANGE_MODES = ("fit", "exact", "clip")
"""How hinge angles outside the humanoid's joint ranges are treated (``hinges_from_local_rotations``)."""
FIT_SMOOTHNESS = 0.05
"""Weight of the frame-to-frame angle change against the rotation error in ``fit_ball_joint_tracks``:
small, so it only picks among near-equal poses (near gimbal lock x and z trade off freely)."""
_FIT_STEP, _FIT_ITERS, _FIT_TOL = 0.3, 2000, 1e-6


def check_range_mode(ranges: str) -> str:
    """``ranges`` if it is one of :data:`RANGE_MODES`, else a one-line error naming them."""
    if ranges not in RANGE_MODES:
        raise InferactError(f"unknown joint-range mode {ranges!r}; use one of {', '.join(RANGE_MODES)}")
    return ranges


def fit_ball_joint_tracks(target: np.ndarray, init: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """In-range XYZ angle tracks (J, T, 3) whose rotations come closest to ``target`` (J, T, 3, 3).

    Maximises sum_t tr(R(a_t)^T T_t) - FIT_SMOOTHNESS * sum_t |a_t - a_{t-1}|^2 by projected gradient
    ascent inside the box ``low`` .. ``high`` (J, 3), from ``init`` (the exact angles, clipped). The
    rotation term is the Frobenius fit; the small smoothness term keeps the track continuous where
    the fit is flat (a hip near gimbal lock, where the exact decomposition flips by 2 rad a frame).
    """
    low, high = low[:, None], high[:, None]
    a = np.clip(init, low, high)
    # derivative of a basic rotation: the same rotation a quarter turn further, less its fixed axis
    fixed = [np.diag(v) for v in np.eye(3)]
    basic = (rot.rot_x, rot.rot_y, rot.rot_z)
    for _ in range(_FIT_ITERS):
        r = [f(a[..., k]) for k, f in enumerate(basic)]
        d = [f(a[..., k] + np.pi / 2) - fixed[k] for k, f in enumerate(basic)]
        grad = np.stack([np.einsum("...ij,...ij->...", d[0] @ r[1] @ r[2], target),
                         np.einsum("...ij,...ij->...", r[0] @ d[1] @ r[2], target),
                         np.einsum("...ij,...ij->...", r[0] @ r[1] @ d[2], target)], -1)
        lap = np.zeros_like(a)
        lap[:, 1:] += a[:, 1:] - a[:, :-1]
        lap[:, :-1] += a[:, :-1] - a[:, 1:]
        nxt = np.clip(a + _FIT_STEP * (grad - 2 * FIT_SMOOTHNESS * lap), low, high)
        done = np.abs(nxt - a).max() < _FIT_TOL
        a = nxt
        if done:
            break
    return a


def hinges_from_local_rotations(local_rotation: np.ndarray, ranges: str = "fit") -> HingeConversion:
    """Convert local xyzw rotations (T, 15, 4) of the humanoid's bodies to its 28 hinge angles.

    3-DoF joints: exact intrinsic XYZ Euler angles (R = Rx Ry Rz), choosing the
    decomposition branch per frame for continuity and range. 1-DoF joints (y axis):
    the projection angle atan2(R02 - R20, R00 + R22), the single hinge closest to
    the local rotation in the Frobenius norm (it gives a smaller FK error than the
    swing-twist angle on the reference clips). Angles are unwrapped over time.

    Real captures do leave the model's ranges (seated and lying hips near gimbal lock
    reach ~90 degrees past the hip x/z limits). The simulated character cannot follow
    them there: a reference-state start beyond a limit is pushed back by the limit in
    the first step (lie_down: the right foot 22 cm off the reference). ``ranges``:

    * ``"fit"`` (default): every 3-DoF joint that leaves its range gets the in-range
      track closest to its rotations (``fit_ball_joint_tracks``), and 1-DoF joints are
      clipped (for one hinge the nearest in-range angle is the closest rotation). On
      lie_down the feet then stay within 6 cm of the exact clip (2.9 cm in 90 % of frames);
    * ``"clip"``: every angle clipped to its range (the feet move ~22 cm on lie_down);
    * ``"exact"``: the exact angles, kept; the violation is only reported.
    """
    check_range_mode(ranges)
    T = local_rotation.shape[0]
    mats = rot.quat_to_matrix(local_rotation)
    dof = np.zeros((T, sk.NUM_DOF))
    for body, first, count in sk.JOINT_BODIES:
        lo, hi = sk.DOF_LOW[first : first + count], sk.DOF_HIGH[first : first + count]
        if count == 3:
            a, b = rot.matrix_to_euler_xyz(mats[:, body])
            angles = _choose_euler_branch(a, b, lo, hi)
        else:
            axis = int(np.argmax(np.abs(sk.JOINTS[first].axis)))
            angles = rot.hinge_angle_projection(mats[:, body], axis)[:, None]
        dof[:, first : first + count] = _unwrap_around_range(angles, lo, hi)
    viol = np.maximum(sk.DOF_LOW - dof, 0) + np.maximum(dof - sk.DOF_HIGH, 0)
    outside = viol > 1e-6
    exact = dof
    if ranges == "clip":
        dof = np.clip(dof, sk.DOF_LOW, sk.DOF_HIGH)
    elif ranges == "fit" and outside.any():
        dof = np.clip(dof, sk.DOF_LOW, sk.DOF_HIGH)
        balls = [(body, first) for body, first, count in sk.JOINT_BODIES
                 if count == 3 and outside[:, first : first + 3].any()]
        if balls:
            cols = np.array([np.arange(first, first + 3) for _, first in balls])  # (J, 3)
            target = np.stack([mats[:, body] for body, _ in balls])
            fitted = fit_ball_joint_tracks(target, np.stack([exact[:, c] for c in cols]), sk.DOF_LOW[cols], sk.DOF_HIGH[cols])
            for j, c in enumerate(cols):
                dof[:, c] = fitted[j]
    return HingeConversion(
        dof=dof,
        out_of_range_frames=int(np.any(outside, axis=1).sum()),
        max_violation=float(viol.max(initial=0.0)),
        worst_dof=sk.DOF_NAMES[int(np.argmax(viol.max(axis=0)))] if outside.any() else "",
        exact=exact,
        clipped=bool(ranges != "exact" and outside.any()),
    )


def root_quaternion_wxyz(local_rotation: np.ndarray) -> np.ndarray:
    """MuJoCo wxyz root orientation (T, 4): the file's rotation[:, 0] is the global pelvis orientation."""
    return rot.xyzw_to_wxyz(rot.normalize(local_rotation[:, 0]))


def local_rotations_from_qpos(qpos: np.ndarray) -> np.ndarray:
    """Inverse conversion: local xyzw rotations (T, 15, 4) of a humanoid qpos track (T, 35)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    T = len(qpos)
    mats = np.tile(np.eye(3), (T, sk.NUM_BODIES, 1, 1))
    mats[:, 0] = rot.quat_to_matrix(rot.wxyz_to_xyzw(qpos[:, 3:7]))
    for body, first, count in sk.JOINT_BODIES:
        R = np.tile(np.eye(3), (T, 1, 1))
        for k in range(count):
            axis = int(np.argmax(np.abs(sk.JOINTS[first + k].axis)))
            R = R @ (rot.rot_x, rot.rot_y, rot.rot_z)[axis](qpos[:, 7 + first + k])
        mats[:, body] = R
    return rot.make_continuous(rot.matrix_to_quat(mats))
