"""Procedural lie: sit on the side edge of a bed, swing the legs up, lie back along it, lie still, get up.

Built in the heading frame of :mod:`inferact.motion.ik`: the person first faces +x
with the bed behind (its long axis along heading y). The stand-to-sit part is the
sit generator's (planted feet, CoM-balanced lowering); then the legs lift off the
floor, the body turns by a quarter yaw about the pelvis while it lies back, and
ends on its back with the feet towards heading +y. The pelvis, upper waist, torso
and head spheres then rest on the bed top (their lying pose is solved in closed
form in :func:`lying_trunk`). Getting up is the first half played backwards, so
the clip is symmetric about the middle of the still lying phase.
"""

from __future__ import annotations

import numpy as np

from inferact.character import skeleton as sk
from inferact.motion import ik
from inferact.motion import procedural_sit as sit
from inferact.motion.ik import DOF
from inferact.motion.motion import GroundTruthObject
from inferact.motion.procedural_checks import geom_samples

BED_SIZE = (2.0, 0.9)  # long axis (object x) and width (object y), metres
WAIST_GAP = 0.008  # the upper-waist sphere, between pelvis and chest, sags less than this short of the top
SLIDE_IN = 0.30  # first guess of the slide onto the bed while lying back (then sized to centre the body)
TURN = np.pi / 2  # yaw turn while lying back: feet end towards heading +y

# lying legs: absolute thigh pitch, knee flexion, ankle_y (almost straight, heels resting)
LIE_LEG = (-np.pi / 2 + 0.05, 0.01, 0.15)
# arms alongside the body when lying (relative joint angles): shoulder x, y, z, elbow, right then left
ARMS_LIE_REL = np.array([-0.25, -0.09, 0.0, -0.1, 0.25, -0.09, 0.0, -0.1])

_SEG = {  # distances along the trunk axis (skeleton table)
    "pelvis": sk.BODIES[0].geoms[0].pos[2],
    "waist": sk.BODIES[0].geoms[1].pos[2],
    "torso_joint": sk.BODY_OFFSETS[sk.BODY_NAMES.index("torso"), 2],
    "torso": sk.BODIES[1].geoms[0].pos[2],
    "neck": sk.BODY_OFFSETS[sk.BODY_NAMES.index("head"), 2],
    "head": sk.BODIES[2].geoms[0].pos[2],
}
_R = {"pelvis": sk.BODIES[0].geoms[0].size[0], "waist": sk.BODIES[0].geoms[1].size[0],
      "torso": sk.BODIES[1].geoms[0].size[0], "head": sk.BODIES[2].geoms[0].size[0]}


def lying_trunk() -> tuple[float, float, float]:
    """(pelvis pitch, torso pitch, neck_y) putting the pelvis, torso and head spheres' lowest points level.

    In the sagittal plane a body with pitch p has its z axis along (sin p, cos p); lying on the
    back p is near -pi/2, so each sphere's height relative to the pelvis sphere's depends on the
    cosines of the pitches. The pelvis tilts so the upper waist sags WAIST_GAP short of the top,
    then the chest and the head tilt so their spheres touch the same plane.
    """
    # heights of sphere centres relative to the pelvis sphere centre, all lowest points level
    waist_dz = _R["waist"] + WAIST_GAP - _R["pelvis"]
    cos_p = waist_dz / (_SEG["waist"] - _SEG["pelvis"])
    joint_dz = cos_p * (_SEG["torso_joint"] - _SEG["pelvis"])
    cos_t = (_R["torso"] - _R["pelvis"] - joint_dz) / _SEG["torso"]
    neck_dz = joint_dz + cos_t * _SEG["neck"]
    cos_h = (_R["head"] - _R["pelvis"] - neck_dz) / _SEG["head"]
    # pitch near -pi/2 with the given cosine: p = -pi/2 + asin(cos p)
    p, t, h = (-np.pi / 2 + np.arcsin(c) for c in (cos_p, cos_t, cos_h))
    return float(p), float(t), float(h - t)


def body_extent(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """xy bounds (lo, hi) of every collision geom of one pose ``q`` (35,), sample spheres' radii included."""
    pts, radii, _ = geom_samples(q[None])
    xy = pts[0, :, :2]
    return (xy - radii[:, None]).min(0), (xy + radii[:, None]).max(0)


def _rotate_yaw(qpos: np.ndarray, yaw: np.ndarray, pivot_xy: np.ndarray) -> np.ndarray:
    """Turn each frame's whole body by yaw[t] about the vertical line through pivot_xy[t]."""
    c, s = np.cos(yaw), np.sin(yaw)
    rel = qpos[:, :2] - pivot_xy
    out = qpos.copy()
    out[:, 0] = pivot_xy[:, 0] + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = pivot_xy[:, 1] + s * rel[:, 0] + c * rel[:, 1]
    qz = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)
    out[:, 3:7] = ik.quat_mul(qz, qpos[:, 3:7])
    return out


def lie_motion(height: float, rng: np.random.Generator, fps: float):
    """qpos (T, 35), contact_gt (T,) and the bed (a GroundTruthObject), all in the heading frame."""
    h = float(height)
    ankle_x = sit.seated_ankle_offset(h) + rng.uniform(-0.02, 0.02)
    stand_hip_z = ik.ANKLE_HEIGHT + ik.THIGH + ik.SHIN - sit.STAND_KNEE_DROP
    stand_centre = np.array([ankle_x + 0.01, 0.0, stand_hip_z + ik.PELVIS_SPHERE_Z])
    perch_centre = np.array([0.0, 0.0, h + sk.PELVIS_RADIUS + sit.SEAT_CLEARANCE])
    shift = sit.seat_shift(h)
    seat_centre = perch_centre - [shift, 0.0, 0.0]
    base_seated = sit.SEATED_PELVIS_PITCH - sit.PELVIS_SHARE * sit.SEATED_TORSO_PITCH
    base_back = float(np.interp(h, sit.SEATED_KEY_HEIGHTS, sit.BACK_PITCH_KEYS)) - sit.PELVIS_SHARE * sit.SEATED_TORSO_PITCH
    lie_pitch, lie_torso, lie_neck = lying_trunk()

    # first half timeline (s): stand, lower onto the edge, slide back onto the bed while settling,
    # lift legs, turn and lie back, half the still phase
    t_stand = rng.uniform(0.4, 0.6)
    t_down = rng.uniform(1.6, 1.9)
    t_sit = rng.uniform(0.3, 0.5)
    t_lift = rng.uniform(0.7, 0.8)
    t_turn = rng.uniform(1.6, 1.9)
    t_still = rng.uniform(1.3, 1.5)
    blend = 0.7
    t_touch = t_stand + t_down
    t_lift0 = t_touch + blend + t_sit
    t_turn0 = t_lift0 + t_lift
    t_flat = t_turn0 + t_turn
    half = t_flat + t_still
    n_half = int(round(half * fps))
    t = np.arange(n_half + 1) / fps

    # sit down exactly as the sit generator does (feet planted, CoM over the feet, touch down on
    # the edge, then slide back so the buttocks are on the bed before the legs lift: at high beds
    # the sloping thighs put the edge right under the touch-down pelvis)
    key_t = [0, t_stand, t_touch, t_lift0, half]
    centre = ik.keyframe_track(t, key_t, [stand_centre, stand_centre, perch_centre, seat_centre, seat_centre])
    base = ik.keyframe_track(t, key_t, [0, 0, base_seated, base_back, base_back])
    arms_abs = ik.keyframe_track(t, [0, t_stand, t_touch - 0.2, t_touch + blend + 0.3, half],
                                 [sit.ARMS_STAND, sit.ARMS_STAND, sit.ARMS_REACH, sit.ARMS_LAP, sit.ARMS_LAP])
    perched = ik.keyframe_track(t, key_t, [stand_centre, stand_centre, perch_centre, perch_centre, perch_centre])
    lean = sit.balance_lean(t, perched, base, ankle_x, arms_abs)
    w = ik.keyframe_track(t, [0, t_touch, t_touch + blend, half], [0, 0, 1, 1])
    lean = (1 - w) * lean + w * sit.SEATED_TORSO_PITCH
    track = sit._track(t, centre, lean, base, ankle_x, arms_abs)

    # lie back: the trunk pitches into its lying pose (the pelvis sphere keeps resting on the top)
    back_t = [0, t_turn0, t_flat, half]
    lie_w = ik.keyframe_track(t, back_t, [0, 0, 1, 1])
    track.pelvis_pitch = (1 - lie_w) * track.pelvis_pitch + lie_w * lie_pitch
    track.torso_pitch = (1 - lie_w) * track.torso_pitch + lie_w * lie_torso
    track.neck_pitch = (1 - lie_w) * track.neck_pitch + lie_w * lie_neck
    qpos = ik.assemble_qpos(track, 0.0, np.zeros(2))

    # legs: IK while the feet are planted, then keyframed joint angles (absolute thigh pitch,
    # knee, ankle) from the seated pose through a tuck over the bed's edge to straight legs
    i_sit = int(np.searchsorted(t, t_lift0))
    j = qpos[:, 7:]
    for side in ("right", "left"):
        seated = np.array([j[i_sit, DOF[f"{side}_hip_y"]] + track.pelvis_pitch[i_sit], j[i_sit, DOF[f"{side}_knee"]], j[i_sit, DOF[f"{side}_ankle_y"]]])
        tuck = seated + np.array([-0.55, 0.0, 0.15])
        raised = np.array([-1.9, 0.45, 0.3])
        legs = ik.keyframe_track(t, [0, t_lift0, t_turn0, t_turn0 + 0.55 * t_turn, t_flat, half],
                                 [seated, seated, tuck, raised, LIE_LEG, LIE_LEG])
        later = t >= t_lift0
        j[later, DOF[f"{side}_hip_y"]] = legs[later, 0] - track.pelvis_pitch[later]
        j[later, DOF[f"{side}_knee"]] = legs[later, 1]
        j[later, DOF[f"{side}_ankle_y"]] = legs[later, 2]
    # arms: from the lap to alongside the body (relative angles once the legs lift)
    arm_idx = [DOF[f"{s}_{n}"] for s in ("right", "left") for n in ("shoulder_x", "shoulder_y", "shoulder_z", "elbow")]
    lap_rel = j[i_sit, arm_idx].copy()
    arms_rel = ik.keyframe_track(t, [0, t_lift0, t_turn0 + 0.4 * t_turn, t_flat, half], [lap_rel, lap_rel, lap_rel, ARMS_LIE_REL, ARMS_LIE_REL])
    j[i_sit:, arm_idx] = arms_rel[i_sit:]

    # the bed's side edge: where the seated thighs would start to sink (as for a seat); the
    # sitting frames come before the slide, so the edge is known before the slide is sized
    sit_frames = qpos[: i_sit : 2]
    front = sit.seat_front_edge(sit_frames, h, BED_SIZE[0], BED_SIZE[1])

    # slide in from the edge and turn about the pelvis centre, once the thighs are lifted off the
    # edge (turning earlier sweeps them through the bed's corner); the slide is sized so that the
    # lying body ends centred across the bed (a fixed slide left it hanging over the side at high
    # beds); the correction to the first guess runs in the second half of the turn, once the thighs
    # are clear of the edge (during the first half it drags them through it)
    def slid(extra: float) -> np.ndarray:
        slide = ik.keyframe_track(t, back_t, [0.0, 0.0, SLIDE_IN - shift, SLIDE_IN - shift])
        slide = slide + ik.keyframe_track(t, [0, t_turn0 + 0.5 * t_turn, t_flat, half], [0.0, 0.0, extra, extra])
        yaw = ik.keyframe_track(t, [0, t_turn0 - 0.1 * t_turn, t_flat - 0.1 * t_turn, half], [0.0, 0.0, TURN, TURN])
        pivot = centre[:, :2].copy()
        pivot[:, 0] -= slide
        moved = qpos.copy()
        moved[:, 0] -= slide
        return _rotate_yaw(moved, yaw, pivot)

    # the last frame is past every key, so the extra slide only moves it along heading x: its y
    # bounds hold for the final motion too
    lo, hi = body_extent(slid(0.0)[-1])
    qpos = slid((lo[0] + hi[0]) / 2 - (front - BED_SIZE[1] / 2))

    full = np.concatenate([qpos, qpos[-2::-1]])
    T = len(full)
    time = np.arange(T) / fps
    contact = (time >= t_touch - 0.5 / fps) & (time <= 2 * half - t_touch + 0.5 / fps)

    # the bed: its length centred on the lying body (head top to heels)
    bed = GroundTruthObject("bed", h, front - BED_SIZE[1] / 2, (lo[1] + hi[1]) / 2, -np.pi / 2, (BED_SIZE[0], BED_SIZE[1], h))
    return full, contact, bed
