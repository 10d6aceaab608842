"""Procedural motions: physical plausibility against their own ground-truth support, and input checks."""

import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.character.kinematics import forward_kinematics
from inferact.errors import InferactError
from inferact.motion import ik
from inferact.motion import procedural_checks as pc
from inferact.motion.procedural import synthesize
import motion_checks as mc

TOL = 0.02  # metres: sliding, resting and penetration tolerance of the brief


def _box_local(points, obj):
    """World points (..., 3) in the object's frame."""
    c, s = np.cos(obj.yaw), np.sin(obj.yaw)
    rel = points[..., :2] - np.array([obj.x, obj.y])
    return np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], -1)


def _common_checks(m, kind, height):
    q, obj, contact = m.qpos, m.layout[0], m.contact_gt
    assert len(m.layout) == 1 and obj.support_height == pytest.approx(height)
    assert contact.shape == (m.num_frames,) and contact.dtype == bool
    np.testing.assert_array_equal(m.contact, contact)
    assert 0.15 < contact.mean() < 0.8
    # no joint beyond its range
    j = q[:, 7:]
    assert np.all(j >= sk.DOF_LOW - 1e-9) and np.all(j <= sk.DOF_HIGH + 1e-9)
    # not sunk into the support, not below the floor
    assert mc.support_penetration(q, obj).max() <= TOL
    assert mc.floor_penetration(q).max() <= TOL
    # smooth: bounded linear and angular accelerations of every coordinate
    acc = np.abs(np.diff(m.qvel, axis=0)) * m.fps
    assert acc[:, :3].max() < 5.0, acc[:, :3].max()
    assert acc[:, 3:].max() < 35.0, acc[:, 3:].max()  # rad/s^2; a velocity kink would grow with fps
    # feet planted without sliding while in stance (on the floor or on the support top)
    soles = pc.foot_soles(q)
    stance = mc.foot_stance(soles, m.fps, (0.0, height))
    assert stance.mean() > 0.3
    assert mc.foot_sliding(soles, stance) < TOL
    return soles, stance


@pytest.mark.parametrize("height,seed", [(0.2, 0), (0.45, 1), (0.62, 3), (0.8, 2)])
def test_sit_is_physically_plausible(height, seed):
    m = synthesize("sit", height, seed)
    assert m.name == f"sit_h{height:.2f}_s{seed}"
    assert 8.0 <= m.duration <= 12.0
    soles, stance = _common_checks(m, "sit", height)
    obj, contact = m.layout[0], m.contact_gt
    assert obj.category == ("chair" if 0.3 <= height <= 0.55 else "stool")
    # the pelvis sphere rests on the seat top during contact, inside the footprint, and is above it otherwise
    low = mc.geom_lowest_z(m.qpos, "pelvis")
    assert np.abs(low[contact] - height).max() <= TOL
    assert low[~contact].min() >= height - 1e-6
    pts, _, owner = pc.geom_samples(m.qpos)
    centre = _box_local(pts[:, owner == sk.GEOM_NAMES.index("pelvis")][:, 0], obj)
    w, d, _ = obj.size
    assert np.all(np.abs(centre[contact, 0]) < w / 2) and np.all(np.abs(centre[contact, 1]) < d / 2)
    # seated facing the object's front (+y of the object frame)
    pelvis_x = np.stack([1 - 2 * (m.qpos[:, 5] ** 2 + m.qpos[:, 6] ** 2), 2 * (m.qpos[:, 4] * m.qpos[:, 5] + m.qpos[:, 3] * m.qpos[:, 6])], -1)
    front = np.array([-np.sin(obj.yaw), np.cos(obj.yaw)])
    heading = pelvis_x[contact] / np.linalg.norm(pelvis_x[contact], axis=1, keepdims=True)
    assert np.all(heading @ front > 0.99)
    # balanced: CoM over both planted feet whenever the seat does not carry the body
    free = ~contact
    assert np.all(stance[free].all(axis=1))
    assert mc.com_support_margin(m.qpos, soles, stance)[free].min() > 0.0


@pytest.mark.parametrize("height,seed", [(0.25, 0), (0.45, 1), (0.55, 2), (0.45, 7)])
def test_sit_pelvis_ends_well_behind_the_seat_front_edge(height, seed):
    """Seated properly, not perched: pelvis sphere centre >= 0.10 m behind the front edge, thighs over the seat."""
    m = synthesize("sit", height, seed)
    obj, contact = m.layout[0], m.contact_gt
    pts, radii, owner = pc.geom_samples(m.qpos)
    centre = _box_local(pts[:, owner == sk.GEOM_NAMES.index("pelvis")][:, 0], obj)
    behind_front = obj.size[1] / 2 - centre[:, 1]  # object front = +y
    # the still, seated middle of the contact phase (the slides back and forth bracket it)
    idx = np.flatnonzero(contact)
    seated = idx[len(idx) // 3 : 2 * len(idx) // 3]
    assert behind_front[seated].min() >= 0.10, behind_front[seated].min()
    # touch-down and seat-off on the seat's front part, the pelvis still over the seat
    assert 0.0 < behind_front[idx[0]] < behind_front[seated].min()
    # the thighs rest on the seat (their capsule within TOL of the seat box) without sinking into it
    for g in ("right_thigh", "left_thigh"):
        assert mc.support_penetration(m.qpos, obj, (g,)).max() <= TOL, g
        sel = owner == sk.GEOM_NAMES.index(g)
        gap = (pc.box_signed_distance(pts[seated][:, sel], obj) - radii[sel]).min(axis=1)
        assert gap.max() <= TOL, (g, gap.max())


@pytest.mark.parametrize("height", [0.65, 0.8])
def test_sit_high_stool_perches_with_the_seat_under_the_pelvis(height):
    m = synthesize("sit", height, 0)
    obj, contact = m.layout[0], m.contact_gt
    pts, _, owner = pc.geom_samples(m.qpos[contact])
    centre = _box_local(pts[:, owner == sk.GEOM_NAMES.index("pelvis")][:, 0], obj)
    assert np.all(obj.size[1] / 2 - centre[:, 1] > 0.0)  # on the seat
    assert np.abs(centre[:, 1]).max() < 0.16  # the stool centre not far behind the pelvis


@pytest.mark.parametrize("kind", ["sit", "lie"])
def test_smooth_at_a_high_frame_rate(kind):
    m = synthesize(kind, 0.2, 1, fps=120.0)
    acc = np.abs(np.diff(m.qvel, axis=0)) * m.fps
    assert acc[:, :3].max() < 5.0 and acc[:, 3:].max() < 35.0


@pytest.mark.parametrize("kind", ["sit", "lie"])
def test_deterministic_and_seed_dependent(kind):
    a, b, c = synthesize(kind, 0.45, 5), synthesize(kind, 0.45, 5), synthesize(kind, 0.45, 6)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert a.layout == b.layout
    assert (a.layout[0].x, a.layout[0].yaw) != (c.layout[0].x, c.layout[0].yaw)
    assert np.hypot(a.layout[0].x, a.layout[0].y) < 3.0


@pytest.mark.parametrize("kind", ["sit", "lie"])
def test_fast_enough(kind):
    import time

    t0 = time.perf_counter()
    synthesize(kind, 0.5, 11)
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("height,seed", [(0.15, 0), (0.45, 1), (0.8, 2)])
def test_lie_is_physically_plausible(height, seed):
    m = synthesize("lie", height, seed)
    assert m.name == f"lie_h{height:.2f}_s{seed}"
    assert 12.0 <= m.duration <= 16.0
    soles, stance = _common_checks(m, "lie", height)
    obj, contact = m.layout[0], m.contact_gt
    assert obj.category == "bed"
    np.testing.assert_allclose(obj.size, (2.0, 0.9, height))
    # the pelvis sphere rests on the bed top whenever it is in contact, and is above it otherwise
    low = mc.geom_lowest_z(m.qpos, "pelvis")
    assert np.abs(low[contact] - height).max() <= TOL
    assert low[~contact].min() >= height - 1e-6
    # lying still in the middle (about 3 s): pelvis, waist, chest and head all rest on the top,
    # the body static, inside the footprint and along the bed's long axis (object x)
    t = np.arange(m.num_frames) / m.fps
    lying = np.abs(t - t[-1] / 2) <= 1.2
    assert contact[lying].all()
    for geom in ("pelvis", "upper_waist", "torso", "head"):
        assert np.abs(mc.geom_lowest_z(m.qpos[lying], geom) - height).max() <= TOL, geom
    assert np.abs(m.qvel[lying]).max() < 1e-6
    pts, _, owner = pc.geom_samples(m.qpos[lying])
    trunk = np.stack([pts[:, owner == sk.GEOM_NAMES.index(g)][:, 0] for g in ("pelvis", "torso", "head")], 1)
    local = _box_local(trunk, obj)
    w, d, _ = obj.size
    assert np.all(np.abs(local[..., 0]) < w / 2 - 0.1) and np.all(np.abs(local[..., 1]) < d / 2 - 0.1)
    # the whole lying body (arms and feet too) lies on the top, centred on it both ways
    pts, radii, _ = pc.geom_samples(m.qpos[m.num_frames // 2][None])
    body = _box_local(pts[0], obj)
    lo, hi = (body - radii[:, None]).min(0), (body + radii[:, None]).max(0)
    assert np.all(lo > -np.array([w, d]) / 2) and np.all(hi < np.array([w, d]) / 2), (lo, hi)
    np.testing.assert_allclose((lo + hi) / 2, 0.0, atol=0.01)
    axis = local[:, 2] - local[:, 0]  # pelvis -> head
    assert np.all(np.abs(axis[:, 0]) / np.linalg.norm(axis, axis=1) > 0.99)
    # standing and lowering: balanced over both planted feet
    free = ~contact
    assert np.all(stance[free].all(axis=1))
    assert mc.com_support_margin(m.qpos, soles, stance)[free].min() > 0.0


def test_lying_trunk_spheres_touch_one_plane():
    from inferact.motion.procedural_lie import WAIST_GAP, lying_trunk

    pelvis, torso, neck = lying_trunk()
    assert -np.pi / 2 - 0.2 < pelvis < -np.pi / 2 and -np.pi / 2 < torso < 0
    assert sk.DOF_LOW[ik.DOF["neck_y"]] < neck < sk.DOF_HIGH[ik.DOF["neck_y"]]
    track = ik.PoseTrack(np.array([[0.0, 0.0, 0.5]]), np.array([pelvis]), np.array([torso]), np.array([neck]),
                         np.array([[[0.6, 0.5], [0.6, 0.5]]]), np.zeros((1, 2)), np.zeros((1, 8)))
    q = ik.assemble_qpos(track, 0.3, np.zeros(2))
    lows = {g: mc.geom_lowest_z(q, g)[0] for g in ("pelvis", "upper_waist", "torso", "head")}
    for g in ("torso", "head"):
        assert lows[g] == pytest.approx(lows["pelvis"], abs=1e-9)
    assert lows["upper_waist"] == pytest.approx(lows["pelvis"] + WAIST_GAP, abs=1e-9)


def test_planar_leg_ik_matches_forward_kinematics():
    T = 4
    track = ik.PoseTrack(
        pelvis_centre=np.tile([0.0, 0.0, 0.55], (T, 1)),
        pelvis_pitch=np.array([-0.6, -0.2, 0.0, 0.4]),
        torso_pitch=np.array([0.1, 0.4, 0.8, 1.2]),
        neck_pitch=np.zeros(T),
        ankles=np.tile([[[0.35, 0.05], [0.2, 0.12]]], (T, 1, 1)),
        foot_pitch=np.zeros((T, 2)),
        arms=np.zeros((T, 8)),
    )
    yaw, origin = 0.9, np.array([0.5, -1.0])
    pos, _ = forward_kinematics(ik.assemble_qpos(track, yaw, origin))
    c, s = np.cos(yaw), np.sin(yaw)
    for k, (name, lateral) in enumerate((("right_foot", -ik.HIP_Y), ("left_foot", ik.HIP_Y))):
        p = pos[:, sk.BODY_NAMES.index(name)] - [*origin, 0.0]
        local = np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]], -1)
        np.testing.assert_allclose(local[:, 0], track.ankles[:, k, 0], atol=1e-9)
        np.testing.assert_allclose(local[:, 1], lateral, atol=1e-9)
        np.testing.assert_allclose(local[:, 2], track.ankles[:, k, 1], atol=1e-9)
    # feet flat: sole corners all at the ankle height minus 5 cm
    soles = pc.foot_soles(ik.assemble_qpos(track, yaw, origin))
    np.testing.assert_allclose(soles[:, 0, :, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(soles[:, 1, :, 2], 0.07, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(kind="dance", height=0.4), "unknown procedural motion kind"),
        (dict(kind="sit", height=0.1), "outside the supported range"),
        (dict(kind="sit", height=0.95), "outside the supported range"),
        (dict(kind="lie", height=1.2), "outside the supported range"),
        (dict(kind="vault", height=0.7), "outside the supported range"),
        (dict(kind="sit", height=float("nan")), "outside the supported range"),
        (dict(kind="sit", height=0.4, fps=0), "fps must be > 0"),
        (dict(kind="sit", height=0.4, fps=-30), "fps must be > 0"),
        (dict(kind="sit", height="tall"), "must be numbers"),
        (dict(kind="vault", height=0.35), "outside the supported range"),
        (dict(kind="vault", height=0.1), "outside the supported range"),
    ],
)
def test_bad_input_raises_one_line_error(kwargs, match):
    with pytest.raises(InferactError, match=match) as err:
        synthesize(**kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("height,seed", [(0.15, 0), (0.15, 1), (0.22, 0), (0.3, 0), (0.3, 1)])
def test_vault_is_physically_plausible(height, seed):
    m = synthesize("vault", height, seed)
    q, obj, contact = m.qpos, m.layout[0], m.contact_gt
    assert m.name == f"vault_h{height:.2f}_s{seed}"
    assert 10.0 <= m.duration <= 13.0
    assert obj.category == "other" and obj.support_height == pytest.approx(height)
    assert contact.dtype == bool and 0.2 < contact.mean() < 0.8
    np.testing.assert_array_equal(m.contact, contact)
    j = q[:, 7:]
    assert np.all(j >= sk.DOF_LOW - 1e-9) and np.all(j <= sk.DOF_HIGH + 1e-9)
    assert mc.support_penetration(q, obj).max() <= TOL
    assert mc.floor_penetration(q).max() <= TOL
    acc = np.abs(np.diff(m.qvel, axis=0)) * m.fps
    assert acc[:, :3].max() < 5.0, acc[:, :3].max()
    assert acc[:, 3:].max() < 35.0, acc[:, 3:].max()
    # stance, flat and toe-rolled (pivoting on the sole's front edge): no sliding
    soles = pc.foot_soles(q)
    flat = mc.foot_stance(soles, m.fps, (0.0, height))
    assert flat.mean() > 0.5
    assert mc.foot_sliding(soles, flat) < TOL
    rolling = mc.rolling_stance(soles, m.fps, (0.0, height))
    front = mc.front_edge(soles)
    assert mc.foot_sliding(np.repeat(front[:, :, None], 4, axis=2), rolling) < TOL
    assert rolling.any(axis=1).all()  # always at least one foot down
    # in contact frames a foot stands on the box top (lowest sole corner within TOL), inside its footprint
    lowest = soles[..., 2].min(axis=-1)
    local = _box_local(soles, obj)
    w, d, _ = obj.size
    inside = (np.abs(local[..., 0]) < w / 2).all(-1) & (np.abs(local[..., 1]) < d / 2).all(-1)
    on_top = (np.abs(lowest - height) <= TOL) & rolling & inside
    assert on_top[contact].any(axis=1).all()
    # off the box no foot is near the top height (it starts and ends on the floor)
    assert np.all(lowest[:5] < TOL) and np.all(lowest[-5:] < TOL)
    # balanced: the CoM stays over (or within 3 cm of) the support polygon
    assert mc.rolling_support_margin(q, soles, rolling, (0.0, height)).min() > -0.03


def test_vault_crosses_the_box():
    m = synthesize("vault", 0.25, 3)
    obj = m.layout[0]
    pelvis = _box_local(m.qpos[:, :3], obj)
    # walks along the box's +y (object frame) from before its near face to beyond its far face
    assert pelvis[0, 1] < -obj.size[1] / 2 and pelvis[-1, 1] > obj.size[1] / 2
    assert np.abs(pelvis[:, 0]).max() < obj.size[0] / 2


def test_vault_smooth_at_a_high_frame_rate():
    m = synthesize("vault", 0.2, 1, fps=120.0)
    acc = np.abs(np.diff(m.qvel, axis=0)) * m.fps
    assert acc[:, :3].max() < 5.0 and acc[:, 3:].max() < 35.0


def test_vault_deterministic_seed_dependent_and_fast():
    import time

    t0 = time.perf_counter()
    a = synthesize("vault", 0.25, 5)
    assert time.perf_counter() - t0 < 2.0
    b, c = synthesize("vault", 0.25, 5), synthesize("vault", 0.25, 6)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert a.layout == b.layout
    assert (a.layout[0].x, a.layout[0].yaw) != (c.layout[0].x, c.layout[0].yaw)
    assert np.hypot(a.layout[0].x, a.layout[0].y) < 3.0
