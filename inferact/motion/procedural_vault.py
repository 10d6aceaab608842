"""Procedural vault as a step-over: step up onto a low box, walk across its top, step down the far side.

Built in the heading frame of :mod:`inferact.motion.ik` with the box centred at the
origin and the person walking along heading +x (the box's +y, yaw -pi/2) across its
0.8 m depth. The right foot leads: it steps up just past the near edge, the left
foot is brought up ahead of it near the far edge, then the right steps down beyond
the far edge and the left follows. Every phase is either double support (the centre
of mass moves from one foot to the other) or single support (one foot swings, the
centre of mass stays over the stance foot).

* Feet: planted feet do not move (zero sliding by construction). The foot left
  behind on a step rolls onto its toes about its fixed front sole edge (heel up), as
  people do on a step-up/down: without it the standing leg cannot reach the far
  foothold with the ankle inside its range. Swing feet follow separate min-jerk
  profiles for height (lift, then lower) and for the horizontal carry, which starts
  after the lift and ends before the lowering so the foot clears the box edges.
* Balance: the pelvis position is solved per frame (fixed-point iteration on the
  whole-body centre of mass) so that the CoM follows a min-jerk target track that is
  over the stance foot in single support (laterally 3 cm inside its sole). Legs are
  solved by a 3-D analytic IK (hip roll for the lateral offset, the sagittal 2-link
  chain, ankle Euler angles for a flat or toe-rolled foot).
* Swing legs: a swinging foot's hip-ankle distance is soft-limited below full extension
  (:func:`swing_reach`) and its ankle joints follow a C2 quintic between their planted
  values at lift-off and landing, so neither the knee nor the ankle snaps.
* Height: the pelvis height is keyed at each phase boundary to the highest value
  that keeps every planted ankle within REACH, and min-jerk in between.
"""

from __future__ import annotations

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.character.mjcf import humanoid_model
from inferact.motion import ik
from inferact.motion.ik import DOF
from inferact.motion.motion import GroundTruthObject

BOX_WIDTH, BOX_DEPTH = 0.5, 0.8  # across the walk (object x) and along it (object y), metres
STAND_HIP = ik.THIGH + ik.SHIN - 0.012  # standing hip height above the ankle (soft knees)
REACH = ik.THIGH + ik.SHIN - 0.035  # hip-ankle distance kept below full extension on planted feet
SWING_REACH = ik.THIGH + ik.SHIN - 0.015  # soft limit of a swinging leg's hip-ankle distance
FOOT_Y = 0.08  # lateral ankle offset of each foot from the walk line
COM_INSIDE_Y = 0.03  # single-support CoM target this far inside the stance sole centre line
TOE = np.array([0.045 + 0.0885, -ik.ANKLE_HEIGHT])  # front sole edge (x, z) in the foot frame
HEEL = 0.0885 - 0.045  # sole extent behind the ankle
CLEAR = 0.07  # a swinging sole passes this far above the box top
ARMS = np.array([-0.25, -0.1, 0.0, -0.45, 0.25, -0.1, 0.0, -0.45])  # shoulder x, y, z, elbow (right, left)
BALANCE_ITERS = 6
ANKLE_KNEE, ANKLE_LIMIT = 0.7, 0.9  # soft limit of a swinging foot's ankle_y (range +-0.96 rad)


def _soft_limit(x: np.ndarray, knee: float, limit: float) -> np.ndarray:
    """Identity up to |x| = knee, then saturating smoothly (tanh, C2 at the knee) towards +-limit."""
    a = np.abs(x)
    over = knee + (limit - knee) * np.tanh((a - knee) / (limit - knee))
    return np.sign(x) * np.where(a > knee, over, a)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def leg_ik(hip: np.ndarray, pelvis_pitch: np.ndarray, ankle: np.ndarray, foot_pitch: np.ndarray) -> dict:
    """Joint angles (T,) hip_x, hip_y, knee, ankle_x/y/z putting the ankle at ``ankle`` (T, 3).

    The hip joint is at ``hip`` (T, 3) of a pelvis pitched by ``pelvis_pitch``; the foot ends
    pitched by ``foot_pitch`` (absolute, heel up > 0) with no roll or yaw. Joint order x, y, z
    (MuJoCo composes the hinges of one body in order: R = Rx Ry Rz).
    """
    d = np.einsum("tji,tj->ti", _ry(pelvis_pitch), ankle - hip)  # into the pelvis frame
    roll = np.arctan2(d[:, 1], -d[:, 2])
    vz = -np.sin(roll) * d[:, 1] + np.cos(roll) * d[:, 2]
    thigh, knee = ik.planar_leg_ik(np.zeros((len(d), 2)), np.stack([d[:, 0], vz], -1))
    m = _ry(-(thigh + knee)) @ _rx(-roll) @ _ry(foot_pitch - pelvis_pitch)
    return {
        "hip_x": roll, "hip_y": thigh, "knee": knee,
        "ankle_x": np.arctan2(-m[:, 1, 2], m[:, 2, 2]),
        "ankle_y": np.arcsin(np.clip(m[:, 0, 2], -1, 1)),
        "ankle_z": np.arctan2(-m[:, 0, 1], m[:, 0, 0]),
    }


def toe_rolled_ankle(toe_xz: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Ankle (x, z) of a foot pitched by ``pitch`` (heel up > 0) about its fixed front sole edge ``toe_xz``."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.stack([toe_xz[..., 0] - (c * TOE[0] + s * TOE[1]), toe_xz[..., 1] - (-s * TOE[0] + c * TOE[1])], -1)


def swing(t, t0, t1, a, b, lift_z, pitch0=0.0, carry=(0.3, 0.3), pitch_end=0.5):
    """Ankle (T, 3) and foot pitch (T,) of a foot swinging from ``a`` to ``b`` (ankle x, y, z) over [t0, t1].

    Height rises to ``lift_z`` over the first 45 % and lowers to b's over the last 45 % (the two
    min-jerk steps overlap smoothly); the horizontal carry runs over the middle, leaving the
    fractions ``carry`` of the swing at either end, so the foot is up before it moves over an edge.
    A toe-rolled start pitch returns to flat over the first half.
    """
    span = t1 - t0
    s = (t - t0) / span
    up = ik.minjerk(s / 0.45)
    down = ik.minjerk((s - 0.55) / 0.45)
    mv = ik.minjerk((s - carry[0]) / (1 - carry[0] - carry[1]))
    a, b = np.asarray(a, float), np.asarray(b, float)
    xy = a[:2] + mv[:, None] * (b[:2] - a[:2])
    z = a[2] + up * (lift_z - a[2]) + down * (b[2] - lift_z)
    pitch = pitch0 * (1 - ik.minjerk(s / pitch_end))
    return np.concatenate([xy, z[:, None]], -1), pitch


def _centre_of_mass(qpos: np.ndarray) -> np.ndarray:
    model = humanoid_model()
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), 3))
    for t, q in enumerate(qpos):
        data.qpos[: sk.QPOS_DIM] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        out[t] = data.subtree_com[1]
    return out


def swing_reach(hip: np.ndarray, ankle: np.ndarray, swinging: np.ndarray) -> np.ndarray:
    """Ankle targets (T, 3) with a swinging foot's hip-ankle distance soft-limited below full extension.

    Near full extension the knee angle changes without bound per unit of leg length, so a swing
    foot left behind a moving pelvis would snap the knee; its target is pulled towards the hip
    instead (identity up to REACH, C2 saturation towards SWING_REACH).
    """
    d = ankle - hip
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    soft = _soft_limit(n, REACH, SWING_REACH)
    return np.where(swinging[:, None], hip + d * soft / np.maximum(n, 1e-9), ankle)


def _assemble(root, pitch, lean, feet, foot_pitch, swinging=None):
    """qpos (T, 35) in the heading frame from the root (hip-level pelvis origin), trunk pitches and feet."""
    T = len(root)
    q = np.zeros((T, sk.QPOS_DIM))
    q[:, :3] = root
    q[:, 3:7] = ik.quat_yaw_pitch(np.zeros(T), pitch)
    j = q[:, 7:]
    j[:, DOF["abdomen_y"]] = lean - pitch
    j[:, DOF["neck_y"]] = -0.5 * lean
    arms = np.tile(ARMS, (T, 1))
    for k, (side, sign) in enumerate((("right", -1.0), ("left", 1.0))):
        hip = root + np.array([0.0, sign * ik.HIP_Y, 0.0])
        ankle = feet[:, k] if swinging is None else swing_reach(hip, feet[:, k], swinging[:, k])
        for name, val in leg_ik(hip, pitch, ankle, foot_pitch[:, k]).items():
            j[:, DOF[f"{side}_{name}"]] = val
        for n, name in enumerate(("shoulder_x", "shoulder_y", "shoulder_z", "elbow")):
            j[:, DOF[f"{side}_{name}"]] = arms[:, 4 * k + n]
        j[:, DOF[f"{side}_shoulder_y"]] -= 0.6 * lean  # arms keep hanging as the trunk leans
    return q


def vault_motion(height: float, rng: np.random.Generator, fps: float):
    """qpos (T, 35), contact_gt (T,) and the box (a GroundTruthObject), all in the heading frame."""
    qpos, contact, box, _ = vault_keyed(height, rng, fps)
    return qpos, contact, box


def vault_keyed(height: float, rng: np.random.Generator, fps: float):
    """As :func:`vault_motion`, plus the phase boundary times (s) (see PHASES)."""
    h = float(height)
    near, far = -BOX_DEPTH / 2, BOX_DEPTH / 2
    floor_a, top_a = ik.ANKLE_HEIGHT, h + ik.ANKLE_HEIGHT  # ankle heights of flat feet
    x_b = near - TOE[0] - rng.uniform(0.10, 0.12) - 0.4 * (h - 0.15)  # toes 10-12 cm (+ 6 at 0.3 m) off the edge
    x_r = near + HEEL + rng.uniform(0.04, 0.06)  # right foot up just past the near edge
    x_l = far - TOE[0] - rng.uniform(0.02, 0.04)  # left foot up near the far edge
    x_a = far + HEEL + rng.uniform(0.02, 0.04)  # right foot down just beyond the far edge
    ry, ly = -FOOT_Y, FOOT_Y
    roll_up = float(np.interp(h, [0.15, 0.4], [0.25, 0.6]))  # toe roll of the left foot before each lift
    roll_down = float(np.interp(h, [0.15, 0.4], [0.3, 0.85]))
    roll_top = 0.65  # toe roll of the right foot on the top before it steps down

    dur = np.array([0.5, 0.7, 1.5, 1.3, 2.0, 1.0, 2.0, 1.0, 1.5, 0.7]) * rng.uniform(0.95, 1.05, 10)
    k = np.concatenate([[0.0], np.cumsum(dur)])
    T = int(round(k[-1] * fps)) + 1
    t = np.arange(T) / fps

    # phases: 0 stand | 1 weight onto the left | 2 right steps up | 3 weight onto the right (left
    # heel rises) | 4 left steps up | 5 weight onto the left | 6 right steps down (left heel rises) |
    # 7 weight onto the right | 8 left steps down | 9 stand. Keys k[i] start phase i.
    R0, R1, R2 = (x_b, ry, floor_a), (x_r, ry, top_a), (x_a, ry, floor_a)
    L1, L2 = (x_l, ly, top_a), (x_a, ly, floor_a)
    feet = np.zeros((T, 2, 3))
    fp = np.zeros((T, 2))
    feet[:, 0] = np.where((t < k[3])[:, None], R0, np.where((t < k[7])[:, None], R1, R2))
    d = np.diff(k)
    # the right heel rises on the top while the weight moves to the left (a trailing flat foot
    # would bend the ankle past its range before the lift)
    roll_r = ik.keyframe_track(t, [0, k[5], k[6], k[7]], [0, 0, roll_top, 0])
    r1 = toe_rolled_ankle(np.array([x_r + TOE[0], h]), roll_r)
    on_top = (t >= k[5]) & (t <= k[6])
    feet[on_top, 0] = np.stack([r1[:, 0], np.full(T, ry), r1[:, 1]], -1)[on_top]
    fp[:, 0] = np.where(on_top, roll_r, 0.0)
    lift_r = toe_rolled_ankle(np.array([x_r + TOE[0], h]), np.array(roll_top))
    # stepping down, the toe-rolled foot still lifts 5 cm before it is carried forward (dragged
    # forward with a straight leg the knee would snap into flexion)
    for t0, t1, a, b, p0, carry, lift in ((k[2], k[3], R0, R1, 0.0, (0.3, 0.3), top_a + CLEAR),
                                          (k[6], k[7], (lift_r[0], ry, lift_r[1]), R2, roll_top, (0.2, 0.35),
                                           max(top_a + CLEAR, lift_r[1] + 0.05))):
        sel = (t > t0) & (t < t1)
        feet[sel, 0], fp[sel, 0] = swing(t[sel], t0, t1, a, b, lift, p0, carry=carry)
    # the heel rises only once the CoM has left that foot (its support shrinks to the toe edge)
    roll_l = ik.keyframe_track(t, [0, k[3] + 0.4 * d[3], k[4], k[5], k[6] + 0.5 * d[6], k[7], k[8], k[9], k[10]],
                               [0, 0, roll_up, 0, 0, 0.7 * roll_down, roll_down, 0, 0])
    a0 = toe_rolled_ankle(np.array([x_b + TOE[0], 0.0]), roll_l)
    a1 = toe_rolled_ankle(np.array([x_l + TOE[0], h]), roll_l)
    on0 = np.stack([a0[:, 0], np.full(T, ly), a0[:, 1]], -1)
    on1 = np.stack([a1[:, 0], np.full(T, ly), a1[:, 1]], -1)
    feet[:, 1] = np.where((t < k[5])[:, None], on0, np.where((t < k[9])[:, None], on1, L2))
    fp[:, 1] = np.where(t < k[9], roll_l, 0.0)
    i4, i8 = np.searchsorted(t, k[4]), np.searchsorted(t, k[8])
    for t0, t1, a, p0, b, lift in ((k[4], k[5], feet[i4, 1], roll_up, L1, top_a + CLEAR + 0.03),
                                   (k[8], k[9], feet[i8, 1], roll_down, L2, top_a + 0.07)):
        sel = (t > t0) & (t < t1)
        # stepping down the toes stay pointed until the landing (a flat foot would over-bend the ankle)
        feet[sel, 1], fp[sel, 1] = swing(t[sel], t0, t1, a, b, lift, p0, carry=(0.2, 0.3), pitch_end=1.0)

    # CoM target per key: over the stance foot in single support, min-jerk across double support
    cy_r, cy_l = ry + COM_INSIDE_Y, ly - COM_INSIDE_Y
    xb = x_b + 0.045
    com_keys = [(xb, 0.0), (xb, 0.0), (xb, cy_l), (xb, cy_l),
                (x_r - HEEL + 0.05, cy_r), (x_r + 0.05, cy_r),
                (x_l - HEEL + 0.04, cy_l), (x_l + TOE[0] - 0.015, cy_l),
                (x_a - HEEL + 0.05, cy_r), (x_a + 0.045, cy_r), (x_a + 0.045, 0.0)]
    # on the step down the left foot rolls onto its toes while it carries the body: the CoM moves
    # to its toe edge first (extra key half-way through phase 6, once the right foot has come forward)
    com_t = [*k[:7], k[6] + 0.5 * d[6], *k[7:]]
    com_keys.insert(7, (x_l + TOE[0] - 0.015, cy_l))
    com_xy = ik.keyframe_track(t, com_t, np.array(com_keys))
    lean = ik.keyframe_track(t, k, [0.0, 0.0, 0.05, 0.3, 0.4, 0.15, 0.1, 0.3, 0.25, 0.05, 0.0])
    pitch = 0.3 * lean

    # pelvis: xy by the CoM fixed point, z keyed to the highest height reaching the planted ankles
    root = np.zeros((T, 3))
    root[:, :2] = com_xy - np.stack([0.04 * np.ones(T), np.zeros(T)], -1)
    planted = _planted_masks(t, k)
    for _ in range(BALANCE_ITERS):
        root[:, 2] = _hip_z(t, k, root, feet, planted, h)
        q = _assemble(root, pitch, lean, feet, fp, ~planted)
        com = _centre_of_mass(q)
        root[:, :2] += com_xy - com[:, :2]
    root[:, 2] = _hip_z(t, k, root, feet, planted, h)
    qpos = _assemble(root, pitch, lean, feet, fp, ~planted)
    # a swinging foot's ankle_y is a quintic in time between the planted values at lift-off and
    # landing (matching angle, velocity and acceleration there): holding the foot flat in the world
    # instead would make the ankle follow the fast shin swing. Clearance is kept by the lift height.
    for f, side in enumerate(("right", "left")):
        for axis in ("x", "y", "z"):
            col = 7 + DOF[f"{side}_ankle_{axis}"]
            qpos[:, col] = _bridge_swings(qpos[:, col], planted[:, f], fps)
    # on the box: from the right foot's landing on the top until the left lifts off it
    contact = (t >= k[3] - 0.5 / fps) & (t <= k[8] + 0.5 / fps)
    box = GroundTruthObject("other", h, 0.0, 0.0, -np.pi / 2, (BOX_WIDTH, BOX_DEPTH, h))
    return qpos, contact, box, k


def _quintic_bridge(p0, v0, a0, p1, v1, a1, span, s):
    """Quintic Hermite on s in [0, 1] over ``span`` seconds with given end values, velocities, accelerations."""
    v0, v1, a0, a1 = v0 * span, v1 * span, a0 * span**2, a1 * span**2
    h = [1 - 10 * s**3 + 15 * s**4 - 6 * s**5, s - 6 * s**3 + 8 * s**4 - 3 * s**5, 0.5 * (s**2 - 3 * s**3 + 3 * s**4 - s**5),
         10 * s**3 - 15 * s**4 + 6 * s**5, -4 * s**3 + 7 * s**4 - 3 * s**5, 0.5 * (s**3 - 2 * s**4 + s**5)]
    return h[0] * p0 + h[1] * v0 + h[2] * a0 + h[3] * p1 + h[4] * v1 + h[5] * a1


def _bridge_swings(x: np.ndarray, planted: np.ndarray, fps: float) -> np.ndarray:
    """``x`` (T,) with every unplanted run replaced by a C2 quintic bridge between its planted neighbours."""
    out = x.copy()
    T = len(x)
    i = 0
    while i < T:
        if planted[i]:
            i += 1
            continue
        j = i
        while j < T and not planted[j]:
            j += 1
        a, b = i - 1, j  # last planted frame before, first after
        if a < 2 or b > T - 3:
            i = j
            continue
        v0 = (x[a] - x[a - 1]) * fps
        acc0 = (x[a] - 2 * x[a - 1] + x[a - 2]) * fps**2
        v1 = (x[b + 1] - x[b]) * fps
        acc1 = (x[b + 2] - 2 * x[b + 1] + x[b]) * fps**2
        span = (b - a) / fps
        s = (np.arange(a, b + 1) - a) / (b - a)
        out[a : b + 1] = _quintic_bridge(x[a], v0, acc0, x[b], v1, acc1, span, s)
        i = j
    return out


def _planted_masks(t, k):
    """(T, 2) which feet are planted (not swinging)."""
    right = ~(((t > k[2]) & (t < k[3])) | ((t > k[6]) & (t < k[7])))
    left = ~(((t > k[4]) & (t < k[5])) | ((t > k[8]) & (t < k[9])))
    return np.stack([right, left], -1)


def _hip_z(t, k, root, feet, planted, h):
    """Pelvis height: at each key the highest (<= standing over the lower planted foot) reaching every planted ankle."""
    idx = np.clip(np.searchsorted(t, k), 0, len(t) - 1)
    at_key = _planted_masks(np.asarray(k), k)  # a foot about to lift or just landed counts as planted
    zs = []
    for n, i in enumerate(idx):
        zc = []
        for f in range(2):
            if not at_key[n, f]:
                continue
            hip = root[i, :2] + [0.0, (-1 if f == 0 else 1) * ik.HIP_Y]
            a = feet[i, f]
            horiz = np.linalg.norm(a[:2] - hip)
            zc.append(a[2] + np.sqrt(max(REACH**2 - horiz**2, 0.0)))
            zc.append(a[2] + STAND_HIP)
        zs.append(min(zc))
    return ik.keyframe_track(t, k, np.array(zs))
