"""The tracking env on both physics backends (MJX and native MuJoCo), on CPU: jit + shapes,
contact flag, NaN-safe resets, truncation, validation, and the two backends' agreement.

One env per backend, two jitted programs each (vmapped reset and step over 2 envs), shared by all tests.
The MJX cases and the backends' agreement are ``slow`` (``make test-all``): compiling the MJX step on
XLA:CPU alone takes about 100 s on 2 cores; ``make test`` runs every test on the native backend (the CPU
default) and still builds the MJX env (``test_bad_layouts_and_motions_fail_before_compiling``).
"""

import functools

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.derive import motion_from_qpos
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot
from inferact.sim.config import EnvConfig
from inferact.sim.env import METRIC_KEYS, TrackingEnv
from inferact.sim.native_env import NativeTrackingEnv
from inferact.sim.observation import observation_size

SEAT_TOP = 0.405
FACING_X = -np.pi / 2  # the object's front (+y) turned to face +x, where the humanoid looks
CONFIG = EnvConfig(
    episode_length=12,  # > the 10 steps of the backends' agreement test: one uninterrupted episode
    # the held pose falls behind the seated clip by more than the 0.3 m default within those 10 steps
    termination_distance=0.5,
    # no box-box pairs (feet) in the test model: they are the slowest collision function to compile on CPU
    object_contact_geoms=("pelvis", "upper_waist", "torso", "right_thigh", "left_thigh", "right_shin", "left_shin"),
)


def seat_object() -> ObjectSpec:
    """A hand-made chair: a seat block with its top at 0.405 m and a backrest behind it (-y)."""
    return ObjectSpec(
        "test_chair", "chair",
        (Box((0.0, 0.0, SEAT_TOP / 2), (0.25, 0.25, SEAT_TOP / 2)), Box((0.0, -0.22, 0.65), (0.22, 0.03, 0.25))),
        support_height=SEAT_TOP,
    )


def sitting_clip(frames: int = 90):
    """A still seated pose: hips flexed 90 deg, knees 90 deg, thighs resting on the seat, feet on the floor."""
    q = np.zeros(sk.QPOS_DIM)
    q[3] = 1.0
    for side in ("right", "left"):
        q[7 + sk.DOF_NAMES.index(f"{side}_hip_y")] = -np.pi / 2
        q[7 + sk.DOF_NAMES.index(f"{side}_knee")] = np.pi / 2
    q[2] = SEAT_TOP + 0.055  # thigh capsule radius
    return motion_from_qpos("sit", 30.0, np.repeat(q[None], frames, 0))


BACKENDS = {"mjx": TrackingEnv, "native": NativeTrackingEnv}


@functools.cache
def backend_env(backend: str):
    """(env, (jitted vmapped reset, jitted vmapped step)) of the seated test scene on ``backend``."""
    layout = Layout((Slot("test_chair", Placement(0.0, 0.0, FACING_X)),))
    env = BACKENDS[backend]([sitting_clip()], [seat_object()], layout, CONFIG)
    return env, (jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step)))


@pytest.fixture(scope="module", params=[pytest.param("mjx", marks=pytest.mark.slow), "native"])
def env(request):
    return backend_env(request.param)[0]


@pytest.fixture(scope="module")
def fns(env):
    return backend_env(env.backend)[1]


@pytest.fixture(scope="module")
def start(env, fns):
    return fns[0](jax.random.split(jax.random.PRNGKey(0), 2))


def _hold_pose_action(env, n=2):
    target = np.asarray(env.library.qpos[0, 7:])
    return jnp.asarray(np.repeat(sk.target_to_action(target)[None], n, 0), jnp.float32)


def test_reset_and_step_shapes(env, fns, start):
    assert env.observation_size == observation_size(1) == 256 and env.action_size == 28
    assert start.obs.shape == (2, 256) and np.all(np.isfinite(np.asarray(start.obs)))
    assert start.info["layout_ids"].shape == (2, 1) and start.info["layout_q"].shape == (2, 1, 3)
    assert set(start.metrics) == set(METRIC_KEYS)
    t = np.asarray(start.info["ref_time"])
    assert np.all((t >= 0) & (t <= float(env.library.duration[0]))) and len(set(t.tolist())) == 2  # random start frames
    s = fns[1](start, _hold_pose_action(env))
    assert s.obs.shape == (2, 256) and s.reward.shape == (2,) and s.done.shape == (2,)
    for leaf in (s.obs, s.reward, *s.metrics.values()):
        assert np.all(np.isfinite(np.asarray(leaf)))
    r = np.asarray(s.reward)
    assert np.all((r > 0.3) & (r <= 0.95 + 1e-6))  # holding the reference pose tracks it well
    assert set(s.metrics) == set(METRIC_KEYS) and set(s.info) == set(start.info)
    np.testing.assert_array_equal(np.asarray(s.obs[:, -4:]), np.asarray(start.obs[:, -4:]))  # slot block: id, x, y, yaw
    np.testing.assert_allclose(np.asarray(s.obs[0, -4:]), [0.0, 0.0, 0.0, FACING_X], atol=1e-6)


def test_contact_flag_seated_vs_apart(env, fns, start):
    state = env.set_layout(start, np.zeros((2, 1), np.int32), np.array([[[0.0, 0.0, FACING_X]], [[3.0, 0.0, FACING_X]]]))
    np.testing.assert_allclose(np.asarray(state.obs[1, -3:]), [3.0, 0.0, FACING_X], atol=1e-6)
    s = fns[1](state, _hold_pose_action(env))
    np.testing.assert_array_equal(np.asarray(s.metrics["contact"]), [1.0, 0.0])


def test_nan_in_one_env_resets_only_that_env(env, fns, start):
    clean = fns[1](start, _hold_pose_action(env))
    data = start.data.replace(qpos=start.data.qpos.at[1, 10].set(jnp.nan))
    s = fns[1](start.replace(data=data), _hold_pose_action(env))
    np.testing.assert_array_equal(np.asarray(s.metrics["nan_resets"]), [0.0, 1.0])
    assert np.all(np.isfinite(np.asarray(s.obs))) and np.all(np.isfinite(np.asarray(s.data.qpos)))
    assert float(s.reward[1]) == 0.0 and float(s.done[1]) == 1.0 and int(s.info["step"][1]) == 0
    np.testing.assert_allclose(np.asarray(s.obs[0]), np.asarray(clean.obs[0]), atol=1e-5)
    assert float(s.reward[0]) == pytest.approx(float(clean.reward[0]), abs=1e-5)


def test_time_limit_truncates_and_auto_resets(env, fns, start):
    info = {**start.info, "ref_time": jnp.zeros(2), "step": jnp.zeros(2, jnp.int32)}
    s = start.replace(info=info)
    action = _hold_pose_action(env)
    for i in range(CONFIG.episode_length):
        s = fns[1](s, action)
        if i < CONFIG.episode_length - 1:
            assert np.all(np.asarray(s.done) == 0.0), f"ended early at step {i}: {s.metrics}"
    np.testing.assert_array_equal(np.asarray(s.done), [1.0, 1.0])
    np.testing.assert_array_equal(np.asarray(s.info["truncation"]), [1.0, 1.0])
    np.testing.assert_array_equal(np.asarray(s.info["step"]), [0, 0])
    np.testing.assert_array_equal(np.asarray(s.info["ref_frame_index"]), [12, 12])  # the step that ended: 12 frames in


def test_bad_layouts_and_motions_fail_before_compiling(env):
    chair, clip = [seat_object()], [sitting_clip(4)]
    cases = [
        (Layout((Slot("sofa_that_does_not_exist"),)), "unknown object"),
        (Layout((Slot("test_chair", Placement(float("nan"), 0.0, 0.0)),)), "not finite"),
        (Layout((Slot("test_chair"), Slot("test_chair"))), "raise num_slots"),
    ]
    for layout, message in cases:
        with pytest.raises(InferactError, match=message):
            TrackingEnv(clip, chair, layout, CONFIG)
    bad = SimpleNamespace(name="bad", fps=30.0, qpos=np.zeros((4, 36)), qvel=np.zeros((4, 34)),
                          body_pos=np.zeros((4, 15, 3)), contact=np.zeros(4, bool))
    with pytest.raises(InferactError, match="does not fit"):
        TrackingEnv([bad], chair, None, CONFIG)
    with pytest.raises(InferactError, match="ids must be in"):
        env.set_layout(None, np.array([5]), np.zeros((1, 3)))
    with pytest.raises(InferactError, match="unknown env config key"):
        CONFIG.override(num_slot=2)


@pytest.mark.slow
def test_backends_agree_on_the_same_states_and_targets():
    """Same reference state, same PD targets (60 % of the held seated pose: the body moves ~0.23 m and
    keeps hitting the seat, with no episode end in the 10 steps): body positions after 1 control step
    within 1 cm, over 10 within 5 cm, every step's contact flag equal. Measured: 1.4 mm after 1 step,
    at most 1.4 mm over the 10 (float32 vs float64 and the solver's warm start)."""
    trajectories = {}
    for backend in sorted(BACKENDS):
        env, (_, step) = backend_env(backend)
        s = jax.jit(jax.vmap(lambda k: env.reset_to(k, 0, 0.0)))(jax.random.split(jax.random.PRNGKey(0), 2))
        action = 0.6 * _hold_pose_action(env)
        body, contact = [], []
        for _ in range(10):
            s = step(s, action)
            assert not np.asarray(s.done).any(), "an episode ended: the comparison needs one uninterrupted episode"
            body.append(np.asarray(env_body_positions(env, s)[0]))
            contact.append(np.asarray(s.metrics["contact"]))
        trajectories[backend] = np.array(body), np.array(contact)
    (b_mjx, c_mjx), (b_nat, c_nat) = trajectories["mjx"], trajectories["native"]
    err = np.linalg.norm(b_mjx - b_nat, axis=-1).max(axis=-1)
    assert np.abs(b_mjx[-1] - b_mjx[0]).max() > 0.05, "the test motion should move the body"
    assert err[0] < 0.01 and err.max() < 0.05, err
    np.testing.assert_array_equal(c_mjx, c_nat)


def env_body_positions(env, state):
    """Body positions (N, 15, 3) of a batched state, from the backend's own kinematics."""
    if env.backend == "native":
        return env.physics.kinematics(np.asarray(state.data.qpos, np.float64))
    return np.asarray(state.data.xpos[:, 1:1 + sk.NUM_BODIES])


@pytest.mark.parametrize("change, message", [({"backend": "bogus"}, "env.backend must be one of"),
                                             ({"threads": 0}, "env.threads must be a positive integer")])
def test_bad_backend_settings_are_one_line_errors(change, message):
    with pytest.raises(InferactError, match=message):
        CONFIG.override(**change)


def test_first_frame_starts_mix_frame_zero_into_reference_state_init():
    """env.first_frame_start_prob: that share of resets starts at frame 0, the rest at random frames;
    0 (the default, the paper's RSI) leaves the random stream as it was."""
    import dataclasses

    layout = Layout((Slot("test_chair", Placement(0.0, 0.0, FACING_X)),))
    keys = jax.random.split(jax.random.PRNGKey(3), 200)
    times = {}
    for p in (0.0, 0.5, 1.0):
        config = dataclasses.replace(CONFIG, first_frame_start_prob=p)
        env = NativeTrackingEnv([sitting_clip()], [seat_object()], layout, config)
        times[p] = np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).info["ref_time"]))(keys))
    assert np.all(times[1.0] == 0.0)
    assert not np.any(times[0.0] == 0.0)
    first = times[0.5] == 0.0
    assert 0.35 < first.mean() < 0.65
    assert np.all(times[0.5][~first] > 0.0)
    with pytest.raises(InferactError, match="first_frame_start_prob"):
        EnvConfig(first_frame_start_prob=-0.1)


def test_termination_scale_widens_training_bounds_and_evaluation_drops_it():
    """env.termination_scale_start: the env carries the scale in its state (through resets), ends an
    episode only past scale x termination_distance, the tracker's hook lowers it by env steps, and the
    evaluation env has fixed 1x bounds."""
    import dataclasses

    from inferact.eval.tracking import EvalConfig, eval_env_config
    from inferact.track.tracker import termination_hook

    config = dataclasses.replace(CONFIG, termination_scale_start=2.0, termination_anneal_timesteps=1000)
    assert [config.termination_scale(n) for n in (0, 500, 1000, 5000)] == [2.0, 1.5, 1.0, 1.0]
    layout = Layout((Slot("test_chair", Placement(0.0, 0.0, FACING_X)),))
    env = NativeTrackingEnv([sitting_clip()], [seat_object()], layout, config)
    reset, step = jax.jit(jax.vmap(lambda k: env.reset_to(k, 0, 0.0))), jax.jit(jax.vmap(env.step))
    start = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    np.testing.assert_array_equal(np.asarray(start.info["termination_scale"]), [2.0, 2.0])
    # env 1 is moved 0.8 m off its reference: past the 0.5 m bound, inside 2 x 0.5
    start = start.replace(data=start.data.replace(qpos=start.data.qpos.at[1, 0].add(0.8)))
    wide = step(start, _hold_pose_action(env))
    np.testing.assert_array_equal(np.asarray(wide.metrics["terminated"]), [0.0, 0.0])
    hook = termination_hook(config, batch_size=500)
    train_state = SimpleNamespace(env_state=start, step=2, replace=lambda **kw: SimpleNamespace(**kw))
    annealed = hook(train_state, None, {}).env_state
    np.testing.assert_array_equal(np.asarray(annealed.info["termination_scale"]), [1.0, 1.0])
    tight = step(annealed, _hold_pose_action(env))
    np.testing.assert_array_equal(np.asarray(tight.metrics["terminated"]), [0.0, 1.0])
    np.testing.assert_array_equal(np.asarray(tight.info["termination_scale"]), [1.0, 1.0])  # kept through env 1's reset
    assert termination_hook(CONFIG, 500) is None
    evaluation = eval_env_config(config, EvalConfig())
    assert not evaluation.anneals_termination and evaluation.termination_distance == CONFIG.termination_distance
    for bad, message in ((dict(termination_scale_start=0.5), "termination_scale_start"),
                         (dict(termination_anneal_timesteps=0), "termination_anneal_timesteps")):
        with pytest.raises(InferactError, match=message):
            dataclasses.replace(CONFIG, **bad)


def test_focus_starts_put_their_share_of_resets_inside_the_window():
    """env.focus_start_prob / focus_start_window: that share of resets starts uniformly inside the window
    (cut at the clip's end), beside the frame-0 share and the uniform rest; bad settings are one-line errors."""
    import dataclasses

    layout = Layout((Slot("test_chair", Placement(0.0, 0.0, FACING_X)),))
    keys = jax.random.split(jax.random.PRNGKey(5), 400)
    config = dataclasses.replace(CONFIG, first_frame_start_prob=0.25, focus_start_prob=0.5, focus_start_window=(2.0, 2.5))
    env = NativeTrackingEnv([sitting_clip()], [seat_object()], layout, config)
    times = np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).info["ref_time"]))(keys))
    first, inside = times == 0.0, (times >= 2.0) & (times <= 2.5)
    assert 0.17 < first.mean() < 0.33 and 0.5 < inside.mean() < 0.68  # 0.5 + the uniform quarter's 0.5 / 3 s
    assert np.all(times <= float(env.library.duration[0]))
    for bad, message in ((dict(focus_start_prob=0.8, first_frame_start_prob=0.25), "focus_start_prob"),
                         (dict(focus_start_window=(2.0, 1.0)), "focus_start_window")):
        with pytest.raises(InferactError, match=message):
            dataclasses.replace(CONFIG, **bad)
    with pytest.raises(InferactError, match="needs env.focus_start_window"):
        NativeTrackingEnv([sitting_clip()], [seat_object()], layout, dataclasses.replace(CONFIG, focus_start_prob=0.3))
    with pytest.raises(InferactError, match="after the end of a clip"):
        NativeTrackingEnv([sitting_clip()], [seat_object()], layout,
                          dataclasses.replace(CONFIG, focus_start_prob=0.3, focus_start_window=(5.0, 6.0)))


def table_top_object() -> ObjectSpec:
    """A table top 4 cm thick whose slab cuts through the seated test pose's pelvis (top at 0.52 m), on one
    post away from the body: the pose only fits it by overlapping it, as chair_mo's reference overlaps
    ``table_dining`` (paper/protocol.md row 20)."""
    return ObjectSpec("test_slab", "table", (Box((0.0, 0.0, 0.50), (0.4, 0.4, 0.02)), Box((0.35, 0.35, 0.24), (0.03, 0.03, 0.24))),
                      support_height=0.52)


@functools.cache
def penetration_env(backend: str):
    """(env, jitted vmapped reset_to, jitted vmapped step) with ``env.max_penetration`` = 2 cm, chair and slab."""
    cfg = CONFIG.override(max_penetration=0.02)
    layout = Layout((Slot("test_chair", Placement(0.0, 0.0, FACING_X)),))
    env = BACKENDS[backend]([sitting_clip()], [seat_object(), table_top_object()], layout, cfg)
    reset = jax.jit(jax.vmap(lambda k, ids, q: env.reset_to(k, 0, 0.5, ids, q)))
    return env, reset, jax.jit(jax.vmap(env.step))


@pytest.mark.parametrize("backend", [pytest.param("mjx", marks=pytest.mark.slow), "native"])
def test_a_body_held_inside_an_object_ends_its_episode_after_the_grace_steps(backend):
    """env 0 sits on the chair, env 1 starts with the slab through its pelvis: env 1's penetration stays over 2 cm
    and its episode ends at step 3 (after the 2 grace steps) by penetration; env 0 goes on, a few mm deep."""
    env, reset, step = penetration_env(backend)
    ids = np.array([[0], [1]], np.int32)
    q = np.array([[[0.0, 0.0, FACING_X]], [[0.0, 0.0, FACING_X]]], np.float32)
    s = reset(jax.random.split(jax.random.PRNGKey(1), 2), ids, q)
    action = _hold_pose_action(env)
    for k in (1, 2):
        s = step(s, action)
        assert not np.asarray(s.done).any(), f"an episode ended at step {k}, inside the grace steps: {s.metrics}"
        assert float(s.metrics["penetration"][1]) > 0.02 and float(s.metrics["penetration"][0]) < 0.02
    s = step(s, action)
    np.testing.assert_array_equal(np.asarray(s.metrics["penetrated"]), [0.0, 1.0])
    np.testing.assert_array_equal(np.asarray(s.done), [0.0, 1.0])
    assert float(s.metrics["terminated"][1]) == 1.0 and float(s.metrics["fell"][1]) == 0.0


def test_the_penetration_metric_without_termination_is_only_a_measurement(fns, start, env):
    """Without ``env.max_penetration`` (the default) the deepest contact is reported, and no episode ends for it."""
    s = fns[1](start, _hold_pose_action(env))
    depth = np.asarray(s.metrics["penetration"])
    assert np.all((depth >= 0.0) & (depth < 0.02)) and not np.asarray(s.metrics["penetrated"]).any()


@pytest.mark.parametrize("change, message", [({"max_penetration": -0.01}, "env.max_penetration must be a depth > 0"),
                                             ({"penetration_grace_steps": -1}, "env.penetration_grace_steps must be")])
def test_bad_penetration_settings_are_one_line_errors(change, message):
    with pytest.raises(InferactError, match=message):
        CONFIG.override(**change)
