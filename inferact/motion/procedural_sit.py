"""Procedural sit: stand in front of a seat, lower onto its front part, slide back, sit, reverse, stand up.

Built in the heading frame of :mod:`inferact.motion.ik` with the pelvis sphere
centre above x = 0 at touch-down. The feet stay planted for the whole clip
(zero sliding by construction); the pelvis follows min-jerk keyframes:

1. standing -> lowering onto the seat's front part, the torso lean solved per
   frame so that the centre of mass stays over the (tucked-in) feet;
2. once the seat carries the weight (contact), the pelvis slides back by
   :func:`seat_shift` while the torso comes upright and the pelvis tilts back
   (posterior tilt lifts the hips so the thighs rest over the seat, not in it);
3. seated still; then the same in reverse and standing up.

The seat is sized so that no geom of any frame sinks into it by more than
THIGH_SINK_LIMIT: with the shin too short for horizontal thighs on chairs,
the thighs slope down to the knees and bound how far forward the seat may
reach. On footstools and chairs (h <= 0.55 m) the seated pelvis centre ends
>= 0.10 m behind the seat's front edge. High stools (h > 0.6 m) leave the
nearly straight legs little room to slide: the character perches near the
front edge (seated pelvis ~0.03-0.08 m behind it), and the stool seat is
shallower so that its centre stays as close under the pelvis as the thigh
clearance allows.
"""

from __future__ import annotations

import numpy as np

from inferact.character import skeleton as sk
from inferact.motion import ik
from inferact.motion.procedural_checks import box_signed_distance, centre_of_mass, geom_samples
from inferact.motion.motion import GroundTruthObject

SEATED_PELVIS_PITCH = -0.8  # posterior pelvic tilt when seated: lifts the hips so the thighs rest, not sink
SEATED_TORSO_PITCH = 0.08
STAND_KNEE_DROP = 0.012  # standing pelvis this much below full leg extension (soft knees)
COM_TARGET_AHEAD = 0.0  # balance target: CoM this far ahead of the ankle (foot spans -0.044..+0.134)
THIGH_SINK_LIMIT = 0.017  # max thigh penetration into the seat's front edge when sizing the seat
LEAN_RANGE = (-0.3, 1.45)  # torso pitch searched by the balance solve (rad)
SEAT_CLEARANCE = 0.004  # seated pelvis sphere this far above the seat top (resting, never sunk)
ABDOMEN_MAX = 1.45  # abdomen_y stays below this (range limit 90 deg)
PELVIS_SHARE = 0.3  # fraction of a forward lean taken by the pelvis (the rest by the abdomen)

NECK_RANGE = (-0.65, 0.9)  # inside neck_y's range (-40, 60 deg)

# arm keyposes: right shoulder x, absolute shoulder pitch, shoulder z, elbow, then left
ARMS_STAND = np.array([-0.12, -0.15, 0.0, -0.3, 0.12, -0.15, 0.0, -0.3])
ARMS_REACH = np.array([-0.1, -1.25, 0.0, -0.1, 0.1, -1.25, 0.0, -0.1])
ARMS_LAP = np.array([-0.25, -0.55, 0.0, -1.05, 0.25, -0.55, 0.0, -1.05])


def seated_ankle_offset(height: float) -> float:
    """Ankle x ahead of the seated pelvis centre: feet tucked in so the CoM can pass over them at seat-off."""
    return float(np.interp(height, [0.2, 0.45, 0.6, 0.8], [0.19, 0.17, 0.12, 0.09]))


def seat_category(height: float) -> str:
    """'stool' below 0.3 m (footstool) and above 0.55 m (high stool), 'chair' in between."""
    return "chair" if 0.3 <= height <= 0.55 else "stool"


def _smooth_max(a, b, sharpness: float = 12.0):
    """max(a, b) rounded off (softplus) so the pelvis pitch has no velocity kink where the abdomen limit engages."""
    return b + np.logaddexp(0.0, sharpness * (a - b)) / sharpness


def _track(t, pelvis_centre, lean, base_pitch, ankle_x, arms):
    """Pose track: torso pitch = lean; the pelvis takes PELVIS_SHARE of it on top of its base tilt."""
    T = len(t)
    arms = arms.copy()
    arms[:, [1, 5]] -= lean[:, None]  # shoulder pitch is given absolute (arms stay pointing where they reach)
    ankles = np.broadcast_to(np.array([[ankle_x, ik.ANKLE_HEIGHT]] * 2), (T, 2, 2)).copy()
    return ik.PoseTrack(
        pelvis_centre=pelvis_centre,
        pelvis_pitch=_smooth_max(base_pitch + PELVIS_SHARE * lean, lean - ABDOMEN_MAX),
        torso_pitch=lean,
        neck_pitch=np.clip(-0.45 * lean, NECK_RANGE[0], NECK_RANGE[1]),
        ankles=ankles,
        foot_pitch=np.zeros((T, 2)),
        arms=arms,
    )


def balance_lean(t, pelvis_centre, base_pitch, ankle_x, arms, iters: int = 30) -> np.ndarray:
    """Per-frame lean (T,) putting the CoM at ankle_x + COM_TARGET_AHEAD (bisection; CoM x grows with lean)."""
    lo = np.full(len(t), LEAN_RANGE[0])
    hi = np.full(len(t), LEAN_RANGE[1])
    target = ankle_x + COM_TARGET_AHEAD
    for _ in range(iters):
        mid = (lo + hi) / 2
        q = ik.assemble_qpos(_track(t, pelvis_centre, mid, base_pitch, ankle_x, arms), 0.0, np.zeros(2))
        ahead = centre_of_mass(q)[:, 0] > target
        hi = np.where(ahead, mid, hi)
        lo = np.where(ahead, lo, mid)
    return (lo + hi) / 2


def seat_front_edge(qpos: np.ndarray, height: float, width: float, depth: float) -> float:
    """Furthest-forward seat front edge (heading x) at which no geom of any frame sinks more than THIGH_SINK_LIMIT.

    The shins are too short for horizontal thighs on chairs and high stools, so the thighs
    slope down to the knees (most at touch-down, where the feet are tucked in for a balanced
    seat-off) and the seat must end where they would otherwise sink in. Scans 0.30 m ahead of
    the touch-down pelvis to 0.40 m behind it in 5 mm steps.
    """
    pts, radii, _ = geom_samples(qpos)
    for front in np.arange(0.30, -0.40, -0.005):
        box = GroundTruthObject("seat", height, front - depth / 2, 0.0, -np.pi / 2, (width, depth, height))
        if (radii - box_signed_distance(pts, box)).max() <= THIGH_SINK_LIMIT:
            return float(front)
    return -0.40


def seat_shift(height: float) -> float:
    """How far the pelvis slides back on the seat after touching down on its front part (m).

    Chairs and footstools: far enough that the thighs lie over the seat and the pelvis ends well
    behind the front edge; high stools: the nearly straight legs leave little room, so a short shift.
    """
    return float(np.interp(height, SEATED_KEY_HEIGHTS, SHIFT_KEYS))




def sit_motion(height: float, rng: np.random.Generator, fps: float):
    """qpos (T, 35), contact_gt (T,) and the seat (a GroundTruthObject), all in the heading frame."""
    h = float(height)
    ankle_x = seated_ankle_offset(h) + rng.uniform(-0.02, 0.02)
    stand_hip_z = ik.ANKLE_HEIGHT + ik.THIGH + ik.SHIN - STAND_KNEE_DROP
    stand_centre = np.array([ankle_x + 0.01, 0.0, stand_hip_z + ik.PELVIS_SPHERE_Z])
    perch_centre = np.array([0.0, 0.0, h + sk.PELVIS_RADIUS + SEAT_CLEARANCE])
    seat_centre = perch_centre - [seat_shift(h), 0.0, 0.0]
    base_seated = SEATED_PELVIS_PITCH - PELVIS_SHARE * SEATED_TORSO_PITCH
    base_back = float(np.interp(h, SEATED_KEY_HEIGHTS, BACK_PITCH_KEYS)) - PELVIS_SHARE * SEATED_TORSO_PITCH

    # timeline (s): stand, lower onto the seat front, slide back, sit, slide forward, rise, stand
    t_stand = rng.uniform(0.8, 1.1)
    t_down = rng.uniform(1.8, 2.2)
    t_slide = rng.uniform(SLIDE_S[0], SLIDE_S[1])
    t_sit = rng.uniform(2.6, 3.0)
    t_up = rng.uniform(1.8, 2.2)
    t_end = rng.uniform(0.8, 1.1)
    t_touch = t_stand + t_down
    t_back = t_touch + t_slide
    t_fwd = t_back + t_sit
    t_off = t_fwd + t_slide
    total = t_off + t_up + t_end
    T = int(round(total * fps)) + 1
    t = np.arange(T) / fps

    # pelvis: a straight min-jerk path between standing and the seat front (no pass over the seat
    # edge before the pelvis has tilted back, which would sink the thighs); the tilt runs with it,
    # then a horizontal slide back on the seat (and forward again before rising)
    key_t = [0, t_stand, t_touch, t_back, t_fwd, t_off, t_off + t_up, total]
    centre = ik.keyframe_track(t, key_t, [stand_centre, stand_centre, perch_centre, seat_centre, seat_centre,
                                          perch_centre, stand_centre, stand_centre])
    base = ik.keyframe_track(t, key_t, [0, 0, base_seated, base_back, base_back, base_seated, 0, 0])
    arms = ik.keyframe_track(t, [0, t_stand, t_touch - 0.2, t_back + 0.3, t_fwd - 0.3, t_off + 0.3, t_off + t_up, total],
                             [ARMS_STAND, ARMS_STAND, ARMS_REACH, ARMS_LAP, ARMS_LAP, ARMS_REACH, ARMS_STAND, ARMS_STAND])

    # balance lean with the pelvis held at the seat front: while the feet carry the body the CoM is
    # over them; on the seat the lean blends into the upright seated torso as the pelvis slides back
    perched = ik.keyframe_track(t, key_t, [stand_centre, stand_centre, perch_centre, perch_centre, perch_centre,
                                           perch_centre, stand_centre, stand_centre])
    lean = balance_lean(t, perched, base, ankle_x, arms)
    w = ik.keyframe_track(t, [0, t_touch, t_back, t_fwd, t_off, total], [0, 0, 1, 1, 0, 0])
    lean = (1 - w) * lean + w * SEATED_TORSO_PITCH
    track = _track(t, centre, lean, base, ankle_x, arms)
    qpos = ik.assemble_qpos(track, 0.0, np.zeros(2))
    contact = (t >= t_touch - 0.5 / fps) & (t <= t_off + 0.5 / fps)

    # the seat: its front edge where the thighs would start to sink, its back behind the pelvis
    category = seat_category(h)
    depth = (0.42 if category == "chair" else 0.36 if h < 0.3 else 0.32) + rng.uniform(-0.03, 0.03)
    width = 0.46 + rng.uniform(-0.03, 0.03)
    front = seat_front_edge(qpos[::2], h, width, depth)
    seat = GroundTruthObject(category, h, front - depth / 2, 0.0, -np.pi / 2, (width, depth, h))
    return qpos, contact, seat


SLIDE_S = (1.0, 1.2)
"""Duration range (s) of the slide back on the seat (and forward again)."""
SEATED_KEY_HEIGHTS = [0.2, 0.4, 0.5, 0.55, 0.65, 0.8]
"""Seat heights (m) of the seated-back keyframe tables below (interpolated in between)."""
SEATED_KEY_HEIGHTS = [0.2, 0.4, 0.5, 0.55, 0.65, 0.8]
# slide back: bounded by the downward thigh slope at the back and by the pelvis staying on the seat at touch
SHIFT_KEYS = [0.10, 0.14, 0.11, 0.09, 0.045, 0.01]
# pelvis pitch when seated back: more posterior tilt where the thighs slope down more (the hips rise)
BACK_PITCH_KEYS = [-0.9, -1.1, -1.2, -1.25, -1.1, -0.9]
