"""Pure pieces of the layout generator: heads, contact gate, pseudo labels, pose clustering, variants."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ablations.variants import VARIANTS, get_variant
from inferact.errors import InferactError
from inferact.layout import contact_gate as cg
from inferact.layout import frame_value as fv
from inferact.layout import generator as gen
from inferact.layout import pose_prior as pp
from inferact.layout.config import GeneratorConfig, PriorConfig

SHAPE = gen.GeneratorShape(num_motions=2, num_slots=2, num_objects=5)
CFG = GeneratorConfig()


def _params(seed=0):
    p = gen.init_generator(jax.random.PRNGKey(seed), SHAPE, CFG)
    # make the heads far from uniform so a wrong index would show
    p["object"][-1]["b"] = jnp.array([2.0, -1.0, 0.5, 0.0, 1.0])
    p["placement"][-1]["b"] = jnp.array([0.3, -0.2, 0.1])
    p["log_std"] = jnp.array([-1.0, -0.5, 0.2])
    return p


def test_log_prob_matches_hand_computation():
    p = _params()
    motion = jnp.array([0, 1])
    ids = jnp.array([[0, 4], [2, 1]])
    u = jnp.array([[[0.1, 0.2, -0.3], [1.0, 0.0, 0.5]], [[-0.4, 0.3, 0.0], [0.2, 0.2, 0.2]]])
    got = np.asarray(gen.log_prob(p, motion, ids, u, SHAPE, CFG))
    logits = np.asarray(gen.object_logits(p, motion, SHAPE))
    mean = np.asarray(gen.placement_mean(p, motion, ids, SHAPE))
    std = np.exp(np.asarray(p["log_std"]))
    for b in range(2):
        for j in range(2):
            lg = logits[b, j]
            lp_obj = lg[ids[b, j]] - math.log(np.exp(lg).sum())
            z = (np.asarray(u[b, j]) - mean[b, j]) / std
            lp_q = sum(-0.5 * z[k] ** 2 - math.log(std[k]) - 0.5 * math.log(2 * math.pi) for k in range(3))
            assert got[b, j] == pytest.approx(lp_obj + lp_q, abs=1e-4)


def test_sampling_follows_the_heads():
    p = _params()
    motion = jnp.zeros((4000,), jnp.int32)
    ids, u, logp = gen.sample(p, jax.random.PRNGKey(1), motion, SHAPE, CFG)
    probs = np.asarray(jax.nn.softmax(gen.object_logits(p, motion[:1], SHAPE)[0, 0]))
    freq = np.bincount(np.asarray(ids[:, 0]), minlength=5) / len(ids)
    assert np.abs(freq - probs).max() < 0.03
    # the Gaussian's spread is the learned std and its mean the network's
    resid = np.asarray(u - gen.placement_mean(p, motion, ids, SHAPE))
    np.testing.assert_allclose(resid.reshape(-1, 3).std(0), np.exp(np.asarray(p["log_std"])), rtol=0.05)
    np.testing.assert_allclose(logp, gen.log_prob(p, motion, ids, u, SHAPE, CFG), atol=1e-5)


def test_per_object_std_samples_and_scores_each_object_with_its_own_spread():
    cfg = GeneratorConfig(per_object_std=True)
    p = gen.init_generator(jax.random.PRNGKey(0), SHAPE, cfg)
    assert p["log_std"].shape == (5, 3)
    p["object"][-1]["b"] = jnp.zeros(5)
    p["log_std"] = jnp.array([[-2.0, -2.0, -2.0], [0.0, 0.0, 0.0], [-1.0, -0.5, 0.3], [-3.0, 0.0, -1.0], [0.5, 0.5, 0.5]])
    motion = jnp.zeros((6000,), jnp.int32)
    ids, u, logp = gen.sample(p, jax.random.PRNGKey(2), motion, SHAPE, cfg)
    resid = np.asarray(u - gen.placement_mean(p, motion, ids, SHAPE))
    first = np.asarray(ids[:, 0])
    for i in range(5):
        np.testing.assert_allclose(resid[first == i, 0].std(0), np.exp(np.asarray(p["log_std"][i])), rtol=0.12)
    np.testing.assert_allclose(logp, gen.log_prob(p, motion, ids, u, SHAPE, cfg), atol=1e-4)
    # the density of one sample uses its own object's std: scoring it with another object's gives another value
    moved = p | {"log_std": p["log_std"].at[2].set(p["log_std"][3])}
    lp, lp_moved = gen.log_prob(p, motion, ids, u, SHAPE, cfg), gen.log_prob(moved, motion, ids, u, SHAPE, cfg)
    changed = np.asarray(jnp.any(ids == 2, axis=1))
    assert np.all(np.abs(np.asarray(lp - lp_moved))[changed].max(axis=1) > 1e-3)
    np.testing.assert_allclose(np.asarray(lp)[~changed], np.asarray(lp_moved)[~changed], atol=1e-5)
    assert gen.object_log_std(p, cfg, 5).shape == (5, 3) and gen.object_log_std(_params(), CFG, 5).shape == (5, 3)


def test_realise_maps_u_into_the_motion_frame():
    frame = gen.placement_frame([np.array([[0.0, 0.0], [2.0, 1.0]]), np.array([[5.0, 5.0], [5.0, 5.1]])], CFG)
    np.testing.assert_allclose(frame.centre, [[1.0, 0.5], [5.0, 5.05]], atol=1e-6)
    np.testing.assert_allclose(frame.half_extent[0], [1.5, 1.0], atol=1e-6)  # (1, 0.5) + 0.5 margin
    q = gen.realise(jnp.array([[[1.0, -1.0, 0.5]]]), jnp.array([0]), frame.centre, frame.half_extent)
    np.testing.assert_allclose(q[0, 0], [2.5, -0.5, math.pi / 2], atol=1e-5)


def test_placement_std_in_metres_and_radians_is_what_realise_does_to_a_step_of_one_std():
    from inferact.layout.outputs import placement_std_units
    frame = gen.placement_frame([np.array([[0.0, 0.0], [2.0, 1.0]])], CFG)
    std_u = np.array([0.1, 0.2, 0.3])
    q0, q1 = (np.asarray(gen.realise(jnp.asarray(u)[None, None], jnp.array([0]), frame.centre, frame.half_extent))[0, 0]
              for u in (np.zeros(3), std_u))
    np.testing.assert_allclose(placement_std_units(frame.half_extent[0], std_u), q1 - q0, atol=1e-5)


def test_contact_gate_zeroes_only_episodes_without_contact():
    gamma = 0.9
    # env 0: one episode (3 steps) without contact; env 1: same rewards with contact at step 1
    reward = jnp.array([[1.0, 1.0], [0.5, 0.5], [0.2, 0.2]])
    done = jnp.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    contact = jnp.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    ok = jnp.ones((3, 2), bool)
    expected = (1 - gamma) * (1.0 + gamma * 0.5 + gamma**2 * 0.2)
    for use_gate, want0 in ((True, 0.0), (False, expected)):
        acc = cg.accumulate(cg.empty_accumulator(2), reward, done, contact, ok, gamma, use_gate)
        r, _ = cg.window_returns(acc, gamma, use_gate)
        assert float(r[0]) == pytest.approx(want0, abs=1e-6)
        assert float(r[1]) == pytest.approx(expected, abs=1e-6)
    np.testing.assert_allclose(cg.contact_gate(jnp.array([2.0, 3.0]), jnp.array([0.0, 4.0])), [0.0, 3.0])


def test_window_return_averages_episodes_and_skips_other_clips():
    gamma = 0.5
    reward = jnp.array([[1.0], [1.0], [1.0], [4.0]])
    done = jnp.array([[1.0], [0.0], [1.0], [0.0]])
    contact = jnp.ones((4, 1))
    ok = jnp.array([[True], [True], [True], [False]])  # the last step is another clip's episode
    acc = cg.accumulate(cg.empty_accumulator(1), reward, done, contact, ok, gamma, True)
    r, acc = cg.window_returns(acc, gamma, True)
    # episodes: [1] -> 0.5 * 1; [1, 1] -> 0.5 * 1.5; the uncounted step adds nothing
    assert float(r[0]) == pytest.approx((0.5 + 0.75) / 2)
    assert float(acc.episodes[0]) == 2.0


def test_pseudo_labels_follow_eq4_on_a_constructed_value_network():
    feats = jnp.asarray(np.linspace(-1, 1, 21, dtype=np.float32)[:, None])
    # V(p, c) = relu(c * p) - relu(-p) * 0 ... built by hand: hidden h = relu(W [p, c]); V = sum(h) - 0.5 c
    params = [{"w": jnp.array([[1.0], [1.0]]), "b": jnp.array([0.0])}, {"w": jnp.array([[1.0]]), "b": jnp.array([0.0])}]
    v1, v0 = fv.frame_value(params, feats, 1.0), fv.frame_value(params, feats, 0.0)
    p = np.asarray(feats[:, 0])
    np.testing.assert_allclose(v1, np.maximum(p + 1, 0), atol=1e-6)
    np.testing.assert_allclose(v0, np.maximum(p, 0), atol=1e-6)
    labels = fv.pseudo_labels(v1, v0)
    np.testing.assert_array_equal(labels, (np.maximum(p + 1, 0) - np.maximum(p, 0)) > 0)
    assert not labels[0] and labels[-1]  # p = -1: both 0 -> no contact


def test_frame_value_trains_to_per_frame_means():
    feats = jnp.asarray(np.eye(4, dtype=np.float32))
    table = fv.empty_targets(4)
    rows = jnp.array([0, 0, 1, 2, 3, 3])
    c = jnp.array([1, 1, 0, 1, 0, 1])
    t = jnp.array([1.0, 3.0, -1.0, 2.0, 0.5, -0.5])
    table = fv.add_targets(table, rows, c, t, jnp.ones(6))
    params = fv.init_frame_value(jax.random.PRNGKey(0), 4, (32,))
    opt, train = fv.make_frame_value_trainer(1e-2, 600)
    params, _, loss = train(params, opt.init(params), feats, table)
    v1, v0 = np.asarray(fv.frame_value(params, feats, 1.0)), np.asarray(fv.frame_value(params, feats, 0.0))
    np.testing.assert_allclose([v1[0], v0[1], v1[2], v0[3], v1[3]], [2.0, -1.0, 2.0, 0.5, -0.5], atol=0.05)
    np.testing.assert_array_equal(fv.pseudo_labels(v1, v0)[3], False)


def test_td_targets():
    r = jnp.array([[1.0], [1.0], [1.0]])
    v = jnp.array([[10.0], [20.0], [30.0]])
    done = jnp.array([[0.0], [1.0], [1.0]])
    trunc = jnp.array([[0.0], [0.0], [1.0]])
    got = fv.td_targets(r, v, jnp.array([40.0]), done, trunc, 0.5)
    np.testing.assert_allclose(got[:, 0], [1 + 0.5 * 20, 1.0, 1 + 0.5 * 30])


def test_clustering_recovers_two_separated_clusters():
    rng = np.random.default_rng(0)
    a = np.c_[rng.normal([0.0, 0.0], 0.05, (60, 2)), rng.normal(0.3, 0.05, 60)]
    b = np.c_[rng.normal([3.0, 1.0], 0.05, (40, 2)), rng.normal(-2.0, 0.05, 40)]
    noise = np.c_[rng.uniform(-1, 4, (30, 2)), rng.uniform(-3, 3, 30)]
    poses = np.concatenate([a, b, noise])
    labels = np.r_[np.ones(100, bool), np.zeros(30, bool)]  # the non-contact frames must be ignored
    pri = pp.cluster_contact_poses(poses, np.ones(len(poses), bool), labels, PriorConfig())
    assert pri.count == 2
    np.testing.assert_allclose(pri.centres[0], [0.0, 0.0, 0.3], atol=0.05)
    np.testing.assert_allclose(pri.centres[1], [3.0, 1.0, -2.0], atol=0.05)
    np.testing.assert_array_equal(pri.sizes, [60, 40])
    centres, weights, counts, heights = pp.prior_arrays([pri, pp.empty_priors()], 1)
    assert counts.tolist() == [1, 0] and centres.shape == (2, 1, 3)
    assert heights.tolist() == [[0.0], [0.0]]  # clustered without support heights


def test_prior_distance_uses_support_point_and_front():
    support = np.array([[0.0, 0.5]])  # support centre 0.5 m in front of the origin
    ids = jnp.array([[0]])
    # yaw 0: front faces +y (heading pi/2); support point = origin + (0, 0.5)
    q = jnp.array([[[1.0, 1.0, 0.0]]])
    exact = jnp.array([[[1.0, 1.5, math.pi / 2]]])
    assert float(pp.prior_sq_distance(ids, q, exact, jnp.ones((1, 1)), support, 0.3)[0, 0]) == pytest.approx(0.0, abs=1e-9)
    off = jnp.array([[[1.3, 1.5, math.pi / 2 + 1.0]]])
    d = float(pp.prior_sq_distance(ids, q, off, jnp.ones((1, 1)), support, 0.3)[0, 0])
    assert d == pytest.approx(0.09 + 0.09, abs=1e-6)
    assert float(pp.prior_sq_distance(ids, q, off, jnp.zeros((1, 1)), support, 0.3)[0, 0]) == pytest.approx(0.09, abs=1e-6)
    # with lying points, a lying cluster (yaw weight 0) is measured from them, a sitting one from the seat's points
    lying = np.array([[0.0, 0.0]])
    assert float(pp.prior_sq_distance(ids, q, off, jnp.zeros((1, 1)), support, 0.3, lying)[0, 0]) == \
        pytest.approx(0.09 + 0.25, abs=1e-6)
    assert float(pp.prior_sq_distance(ids, q, off, jnp.ones((1, 1)), support, 0.3, lying)[0, 0]) == pytest.approx(d, abs=1e-6)


def test_prior_distance_adds_the_support_height_miss_only_when_scaled():
    """prior.height_scale: an object whose support is 6 cm below what the cluster's frames need is 3 x 0.06 m
    farther (squared) at height_scale 3; at 0 (the paper's prior) heights do not count."""
    support, ids = np.array([[0.0, 0.5]]), jnp.array([[0]])
    q, exact = jnp.array([[[1.0, 1.0, 0.0]]]), jnp.array([[[1.0, 1.5, math.pi / 2]]])
    heights, needed = np.array([0.42]), jnp.array([[0.48]])
    args = (ids, q, exact, jnp.ones((1, 1)), support, 0.3, None, heights, needed)
    assert float(pp.prior_sq_distance(*args, height_scale=3.0)[0, 0]) == pytest.approx((3 * 0.06) ** 2, abs=1e-6)
    assert float(pp.prior_sq_distance(*args, height_scale=0.0)[0, 0]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("spec, height", [("proc:sit:0.3", 0.3), ("proc:sit:0.45", 0.45), ("proc:lie:0.5", 0.5)])
def test_support_heights_of_procedural_motions_are_their_supports(spec, height):
    """The lowest point of pelvis and thighs near the pelvis is the support a contact frame needs; the clusters
    carry its median, and the layout loop's priors the cluster's."""
    from inferact.motion.spec import load_motion_spec

    m = load_motion_spec(spec)
    h = pp.support_heights(m.qpos, m.body_pos)
    contact = np.asarray(m.contact_gt, bool)
    assert np.median(h[contact]) == pytest.approx(height, abs=0.006)
    poses, upright = pp.pelvis_poses(m.qpos, m.body_pos)
    pri = pp.cluster_contact_poses(poses, upright, contact, PriorConfig(), h)
    assert pri.heights[0] == pytest.approx(height, abs=0.006) and "heights" in pri.to_dict()
    assert pp.prior_arrays([pri, pp.empty_priors()], 1)[3][:, 0] == pytest.approx([pri.heights[0], 0.0])
    assert pp.cluster_contact_poses(poses, upright, contact, PriorConfig()).heights is None


def test_an_out_of_range_height_scale_is_a_one_line_error():
    from inferact.layout.config import LayoutConfig

    with pytest.raises(InferactError, match="prior.height_scale"):
        LayoutConfig(prior=PriorConfig(height_scale=-1.0)).validate()


def test_pelvis_heading_of_an_upright_pelvis():
    yaw = 0.7
    qpos = np.zeros((1, 35))
    qpos[0, 3:7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    body = np.zeros((1, 15, 3))
    body[0, 0] = [1.0, 2.0, 0.9]
    poses, upright = pp.pelvis_poses(qpos, body)
    np.testing.assert_allclose(poses[0], [1.0, 2.0, yaw], atol=1e-6)
    assert upright[0]


def test_variants_are_data():
    assert set(VARIANTS) == {"full", "no_contact_gate", "no_pose_prior", "plain_rl", "posa_labels", "prior_paper_eq5"}
    assert VARIANTS["prior_paper_eq5"].prior_distance == "paper_eq5" and VARIANTS["full"].prior_distance == "support_front"
    assert not VARIANTS["plain_rl"].use_contact_gate and not VARIANTS["plain_rl"].use_pose_prior
    assert VARIANTS["posa_labels"].label_source == "kinematic"
    with pytest.raises(InferactError, match="unknown variant"):
        get_variant("fll")


def test_paper_eq5_distance_compares_placements_themselves():
    q = jnp.array([[[1.0, 2.0, 0.5]]])
    centre = jnp.array([[[1.0, 1.0, 0.5 + 2 * math.pi - 0.1]]])
    assert float(pp.paper_eq5_sq_distance(q, centre)[0, 0]) == pytest.approx(1.0 + 0.01, abs=1e-5)


def test_curve_interval_gives_at_least_ten_points_or_the_given_spacing():
    import dataclasses

    from inferact.layout.config import LayoutConfig, resolve_config
    from inferact.layout.dual import curve_interval

    cfg = resolve_config(LayoutConfig(preset="paper"), 32)
    n = cfg.ppo.num_iterations
    assert cfg.curve_points == 10 and n // curve_interval(cfg) >= 10
    assert curve_interval(dataclasses.replace(cfg, curve_interval=25)) == 25
    assert curve_interval(dataclasses.replace(cfg, curve_points=0)) == 0


def test_baseline_advantages_subtract_each_start_bin_own_mean():
    """A window's advantage is measured against its (motion, start-time bin) baseline: returns that differ only by
    where the window started give zero advantage, and each bin's running mean moves toward its own windows."""
    from inferact.layout.dual import baseline_advantages

    ret = jnp.array([0.9, 0.9, 0.1, 0.1, 0.2, 0.0])
    group = jnp.array([0, 0, 1, 1, 1, 1])  # motion 0: bins 0 and 1 of K = 2
    base, is_set = jnp.zeros((1, 2)), jnp.zeros((1, 2))
    adv, new_base, new_set = baseline_advantages(ret, group, base, is_set, 0.1)
    np.testing.assert_allclose(np.asarray(new_base), [[0.9, 0.1]], atol=1e-6)  # the first window of a bin sets it
    assert np.asarray(new_set).tolist() == [[1.0, 1.0]]
    assert float(adv[0]) == pytest.approx(0.0, abs=1e-5) and float(adv[2]) == pytest.approx(0.0, abs=1e-5)
    assert float(adv[4]) > 0 > float(adv[5])  # within a bin, the better layout wins
    # one bin for all (K = 1): the start time's variance lands in the advantages
    adv1, base1, _ = baseline_advantages(ret, jnp.zeros(6, jnp.int32), jnp.zeros((1, 1)), jnp.zeros((1, 1)), 0.1)
    assert float(adv1[0]) > 1.0 and float(base1[0, 0]) == pytest.approx(float(jnp.mean(ret)))
    _, later, _ = baseline_advantages(ret, group, new_base, new_set, 0.5)
    np.testing.assert_allclose(np.asarray(later), [[0.9, 0.1]], atol=1e-6)  # means equal to the baselines: unchanged


def test_generator_in_return_units_follows_how_much_better_an_object_is():
    """The generator's own update on a synthetic bandit (no physics): one of 8 objects leads the rest by a
    noise-level 0.03 (noise std 0.15). With unit-std advantages that lead is all the categorical sees and it
    concentrates on the object; in return units (the cpu preset, paper/protocol.md row 18) the lead buys e^(0.03 /
    0.05) ~ 1.8x and the mass stays shared; a lead of 0.3 wins in both."""
    from inferact.layout import generator as gen
    from inferact.layout.config import GeneratorConfig
    from inferact.layout.dual import baseline_advantages

    shape = gen.GeneratorShape(num_motions=1, num_slots=1, num_objects=8)
    B = 256
    motion, mask = jnp.zeros((B,), jnp.int32), jnp.ones((B, 1))

    def top_probability(normalize: bool, lead: float, windows: int = 120) -> float:
        config = GeneratorConfig(entropy_coef=0.05, normalize_advantages=normalize)
        opt = gen.optimizer(config)
        params = gen.init_generator(jax.random.PRNGKey(0), shape, config)
        means = jnp.zeros(8).at[0].set(lead) + 0.3

        def window(carry, _):
            params, opt_state, base, base_set, key = carry
            key, k_s, k_r = jax.random.split(key, 3)
            ids, u, logp = gen.sample(params, k_s, motion, shape, config)
            ret = means[ids[:, 0]] + 0.15 * jax.random.normal(k_r, (B,))
            adv, base, base_set = baseline_advantages(ret, jnp.zeros((B,), jnp.int32), base, base_set, 0.1, normalize)
            batch = {"motion": motion, "ids": ids, "u": u, "mask": mask, "old_logp": logp[:, 0], "adv": adv}
            params, opt_state, _ = gen.update(params, opt_state, batch, shape, config, opt)
            return (params, opt_state, base, base_set, key), None

        carry = (params, opt.init(params), jnp.zeros((1, 1)), jnp.zeros((1, 1)), jax.random.PRNGKey(1))
        (params, *_), _ = jax.jit(lambda c: jax.lax.scan(window, c, None, length=windows))(carry)
        return float(jax.nn.softmax(gen.object_logits(params, motion[:1], shape)[0, 0])[0])

    normalised, in_units = top_probability(True, 0.03), top_probability(False, 0.03)
    assert normalised > 0.5, normalised
    assert in_units < 0.35, in_units
    assert top_probability(False, 0.3) > 0.8
