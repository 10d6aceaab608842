"""Built-in procedural motions with ground-truth support geometry: ``sit``, ``lie``, ``vault``.

:func:`synthesize` is the project's default motion source when no data is
given and the ground truth of the object-selection experiments. Each kind is
generated in a heading frame (see :mod:`inferact.motion.ik`) by a module of
its own, then yawed and moved to a seed-dependent place; the motion carries
its support object in ``layout`` and per-frame ``contact_gt`` labels.

Vault heights are limited to 0.15-0.30 m: the vault is a step-over (one foot at a
time onto the box top and down the far side, :mod:`inferact.motion.procedural_vault`).
Above 0.3 m the trailing (left) shin, driven forward as that foot lifts off the floor,
cuts more than 2 cm into the box's near edge (2.1-2.5 cm at 0.35 m, 5.5 cm at 0.4 m,
however far back the feet start); a higher box needs a hands-on vault or a
knee-up trailing swing, which this generator does not do.

Category rule for seats (:func:`inferact.motion.procedural_sit.seat_category`):
"stool" below 0.3 m (footstool) and above 0.55 m (high stool), "chair" in
between; "bed" for lie; "other" (a plain box, as in the scene catalogue) for vault.
``sit_lie`` (height = the chair's) sits, stands, walks on and lies down on a 0.5 m bed: two objects.
"""

from __future__ import annotations

import numpy as np

from inferact.errors import InferactError
from inferact.motion.derive import motion_from_qpos
from inferact.motion.ik import quat_mul
from inferact.motion.motion import GroundTruthObject, Motion

HEIGHT_RANGES = {"sit": (0.2, 0.8), "lie": (0.15, 0.8), "vault": (0.15, 0.3), "sit_lie": (0.2, 0.8)}
"""Supported support heights (metres) per kind."""
PLACEMENT_RADIUS = 2.0  # object centre within this square half-width of the origin


IMPLEMENTED = ("sit", "lie", "vault", "sit_lie")
"""Kinds with a generator (each kind of HEIGHT_RANGES not listed here raises InferactError)."""


def _generator(kind: str):
    if kind not in IMPLEMENTED:
        raise InferactError(f"procedural motion {kind!r} is not implemented yet (available: {', '.join(IMPLEMENTED)}); use kind 'sit' or load a clip")
    if kind == "vault":
        from inferact.motion.procedural_vault import vault_motion

        return vault_motion
    if kind == "lie":
        from inferact.motion.procedural_lie import lie_motion

        return lie_motion
    from inferact.motion.procedural_sit import sit_motion

    return sit_motion


def to_world(qpos: np.ndarray, obj: GroundTruthObject, yaw: float, centre: np.ndarray):
    """Rotate a heading-frame motion and its object by ``yaw`` and move the object's centre to ``centre``."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    shift = np.asarray(centre, float) - rot @ np.array([obj.x, obj.y])
    out = qpos.copy()
    out[:, :2] = qpos[:, :2] @ rot.T + shift
    out[:, 3:7] = quat_mul(np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]), qpos[:, 3:7])
    obj_yaw = float(np.angle(np.exp(1j * (obj.yaw + yaw))))
    world_obj = GroundTruthObject(obj.category, obj.support_height, float(centre[0]), float(centre[1]), obj_yaw, obj.size)
    return out, world_obj


def synthesize(kind: str, height: float, seed: int = 0, fps: float = 30.0) -> Motion:
    """A procedural ``kind`` motion ("sit", "lie", "vault") onto/over a support of ``height`` metres.

    Deterministic for a given seed; the seed sets the approach yaw, the object's place within
    PLACEMENT_RADIUS of the origin, small timing and pose variations. Raises InferactError for
    an unknown kind, a height outside HEIGHT_RANGES[kind] or fps <= 0.
    """
    if kind not in HEIGHT_RANGES:
        raise InferactError(f"unknown procedural motion kind {kind!r}; use one of {', '.join(HEIGHT_RANGES)}")
    lo, hi = HEIGHT_RANGES[kind]
    try:
        height = float(height)
        fps = float(fps)
    except (TypeError, ValueError):
        raise InferactError(f"height and fps must be numbers, got height={height!r}, fps={fps!r}") from None
    if not (np.isfinite(height) and lo <= height <= hi):
        raise InferactError(f"{kind} height {height} m is outside the supported range [{lo}, {hi}] m; pick a height inside it")
    if not (np.isfinite(fps) and fps > 0):
        raise InferactError(f"fps must be > 0, got {fps}; use e.g. 30")
    if not (10 <= fps <= 240):
        raise InferactError(f"fps {fps} is outside the supported range [10, 240]; use e.g. 30")
    if kind == "sit_lie":  # two interactions (chair, then bed): inferact.motion.procedural_multi
        from inferact.motion.procedural_multi import sit_then_lie

        return sit_then_lie(height, seed=int(seed), fps=fps)
    generator = _generator(kind)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, sum(map(ord, kind)), int(round(height * 1000))])
    qpos, contact, obj = generator(height, rng, fps)
    yaw = rng.uniform(-np.pi, np.pi)
    centre = rng.uniform(-PLACEMENT_RADIUS, PLACEMENT_RADIUS, size=2)
    qpos, world_obj = to_world(qpos, obj, yaw, centre)
    name = f"{kind}_h{height:.2f}_s{int(seed)}"
    return motion_from_qpos(name, fps, qpos, contact=contact, source=f"procedural:{kind}", layout=[world_obj], contact_gt=contact)
