"""The 28-DoF AMP/ASE humanoid as data: bodies, geoms, joints, gains.

Everything else (MJCF text, DoF tables, key-body indices) is derived from the
tables below, so a change of dimensions or gains happens in one place. The
kinematics (body offsets, joint axes and ranges, geom shapes) match the public
AMP humanoid; the values are re-entered here as a table, not copied as MJCF.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class GeomSpec:
    """One collision geom of a body (primitives only: sphere, capsule, box)."""

    name: str
    kind: str  # "sphere" | "capsule" | "box"
    size: tuple[float, ...]  # sphere: (r,), capsule: (r,), box: half extents (x, y, z)
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)  # sphere / box centre in the body frame
    fromto: tuple[float, ...] | None = None  # capsule end points in the body frame
    density: float = 1000.0


@dataclass(frozen=True)
class JointSpec:
    """One hinge DoF with its PD gains and torque limit."""

    name: str
    axis: tuple[float, float, float]
    range_deg: tuple[float, float]
    kp: float  # PD stiffness (N m / rad)
    kd: float  # PD damping (N m s / rad), integrated implicitly as joint damping
    armature: float
    max_torque: float  # actuator force limit (N m)


@dataclass(frozen=True)
class BodySpec:
    """One rigid body: its parent, offset from the parent frame, geoms and hinges (applied x, y, z in order)."""

    name: str
    parent: str | None
    pos: tuple[float, float, float]
    geoms: tuple[GeomSpec, ...]
    joints: tuple[JointSpec, ...] = field(default_factory=tuple)


def _j(name, axis, lo, hi, kp, kd, arm, tau):
    return JointSpec(name, axis, (lo, hi), kp, kd, arm, tau)


X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _ball(prefix, ranges, kp, kd, arm, tau):
    """Three hinges x, y, z sharing gains: the model's stand-in for a ball joint."""
    return tuple(_j(f"{prefix}_{ax}", axis, *r, kp, kd, arm, tau) for ax, axis, r in zip("xyz", (X, Y, Z), ranges))


def _arm(side: str, s: float) -> tuple[BodySpec, ...]:
    """Upper arm, lower arm, hand of one side (s = -1 right, +1 left)."""
    sx = ((-180, 45) if s < 0 else (-45, 180))
    return (
        BodySpec(f"{side}_upper_arm", "torso", (-0.02405, s * 0.18311, 0.24350),
                 (GeomSpec(f"{side}_upper_arm", "capsule", (0.045,), fromto=(0, 0, -0.05, 0, 0, -0.23), density=982),),
                 _ball(f"{side}_shoulder", (sx, (-180, 60), (-90, 90)), 400, 40, 0.02, 100)),
        BodySpec(f"{side}_lower_arm", f"{side}_upper_arm", (0, 0, -0.274788),
                 (GeomSpec(f"{side}_lower_arm", "capsule", (0.04,), fromto=(0, 0, -0.0525, 0, 0, -0.1875), density=1056),),
                 (_j(f"{side}_elbow", Y, -160, 0, 300, 30, 0.01, 70),)),
        BodySpec(f"{side}_hand", f"{side}_lower_arm", (0, 0, -0.258947),
                 (GeomSpec(f"{side}_hand", "sphere", (0.04,), density=1865),)),
    )


def _leg(side: str, s: float) -> tuple[BodySpec, ...]:
    """Thigh, shin, foot of one side (s = -1 right, +1 left)."""
    hx = (-60, 15) if s < 0 else (-15, 60)
    hz = (-60, 35) if s < 0 else (-35, 60)
    return (
        BodySpec(f"{side}_thigh", "pelvis", (0, s * 0.084887, 0),
                 (GeomSpec(f"{side}_thigh", "capsule", (0.055,), fromto=(0, 0, -0.06, 0, 0, -0.36), density=1269),),
                 _ball(f"{side}_hip", (hx, (-140, 60), hz), 500, 50, 0.02, 200)),
        BodySpec(f"{side}_shin", f"{side}_thigh", (0, 0, -0.421546),
                 (GeomSpec(f"{side}_shin", "capsule", (0.05,), fromto=(0, 0, -0.045, 0, 0, -0.355), density=1014),),
                 (_j(f"{side}_knee", Y, 0, 160, 500, 50, 0.02, 150),)),
        BodySpec(f"{side}_foot", f"{side}_shin", (0, 0, -0.409870),
                 (GeomSpec(f"{side}_foot", "box", (0.0885, 0.045, 0.0275), pos=(0.045, 0, -0.0225), density=1141),),
                 _ball(f"{side}_ankle", ((-30, 30), (-55, 55), (-40, 40)), 400, 40, 0.01, 90)),
    )


BODIES: tuple[BodySpec, ...] = (
    BodySpec("pelvis", None, (0, 0, 1.0), (
        GeomSpec("pelvis", "sphere", (0.09,), pos=(0, 0, 0.07), density=2226),
        GeomSpec("upper_waist", "sphere", (0.07,), pos=(0, 0, 0.205), density=2226),
    )),
    BodySpec("torso", "pelvis", (0, 0, 0.236151), (
        GeomSpec("torso", "sphere", (0.11,), pos=(0, 0, 0.12), density=1794),
        GeomSpec("right_clavicle", "capsule", (0.045,), fromto=(-0.0060125, -0.0457775, 0.2287955, -0.016835, -0.128177, 0.2376182), density=1100),
        GeomSpec("left_clavicle", "capsule", (0.045,), fromto=(-0.0060125, 0.0457775, 0.2287955, -0.016835, 0.128177, 0.2376182), density=1100),
    ), _ball("abdomen", ((-60, 60), (-60, 90), (-50, 50)), 1000, 100, 0.02, 200)),
    BodySpec("head", "torso", (0, 0, 0.223894),
             (GeomSpec("head", "sphere", (0.095,), pos=(0, 0, 0.175), density=1081),),
             _ball("neck", ((-50, 50), (-40, 60), (-45, 45)), 100, 10, 0.01, 50)),
    *_arm("right", -1.0),
    *_arm("left", 1.0),
    *_leg("right", -1.0),
    *_leg("left", 1.0),
)

BODY_NAMES: tuple[str, ...] = tuple(b.name for b in BODIES)
BODY_PARENTS: tuple[int, ...] = tuple(-1 if b.parent is None else BODY_NAMES.index(b.parent) for b in BODIES)
BODY_OFFSETS = np.array([b.pos for b in BODIES], dtype=np.float64)
JOINTS: tuple[JointSpec, ...] = tuple(j for b in BODIES for j in b.joints)
DOF_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
NUM_DOF = len(JOINTS)  # 28
NUM_BODIES = len(BODIES)  # 15
QPOS_DIM = 7 + NUM_DOF  # root pos 3 + root quat wxyz 4 + 28 hinges
QVEL_DIM = 6 + NUM_DOF
GEOM_NAMES: tuple[str, ...] = tuple(g.name for b in BODIES for g in b.geoms)

DOF_LOW = np.deg2rad(np.array([j.range_deg[0] for j in JOINTS]))
DOF_HIGH = np.deg2rad(np.array([j.range_deg[1] for j in JOINTS]))
DOF_KP = np.array([j.kp for j in JOINTS])
DOF_KD = np.array([j.kd for j in JOINTS])

# The 12 actuated joints: (body index, first DoF index, DoF count). A body's hinges are
# consecutive in qpos; 3-DoF joints compose as R = Rx(a) Ry(b) Rz(c).
JOINT_BODIES: tuple[tuple[int, int, int], ...] = tuple(
    (bi, sum(len(bb.joints) for bb in BODIES[:bi]), len(b.joints)) for bi, b in enumerate(BODIES) if b.joints
)
NUM_JOINTS = len(JOINT_BODIES)  # 12

KEY_BODY_NAMES = ("right_hand", "left_hand", "right_foot", "left_foot")  # observation keypos and r^k
METRIC_BODY_NAMES = ("right_hand", "left_hand", "right_foot", "left_foot", "head", "pelvis")  # success test
KEY_BODY_IDS = tuple(BODY_NAMES.index(n) for n in KEY_BODY_NAMES)
METRIC_BODY_IDS = tuple(BODY_NAMES.index(n) for n in METRIC_BODY_NAMES)

PELVIS_RADIUS = BODIES[0].geoms[0].size[0]
PELVIS_GEOM_OFFSET_Z = BODIES[0].geoms[0].pos[2]


def action_to_target(action: np.ndarray) -> np.ndarray:
    """Map an action in [-1, 1] per DoF to a PD target inside the joint range."""
    mid, half = (DOF_HIGH + DOF_LOW) / 2, (DOF_HIGH - DOF_LOW) / 2
    return mid + half * action


def target_to_action(target: np.ndarray) -> np.ndarray:
    """Inverse of :func:`action_to_target` (used to start PD targets at a reference pose)."""
    mid, half = (DOF_HIGH + DOF_LOW) / 2, (DOF_HIGH - DOF_LOW) / 2
    return (target - mid) / half
