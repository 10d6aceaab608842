"""Controller networks: Gaussian log-probs, scene embedding rows, normaliser statistics, layout checks."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.rl.config import NetworkConfig
from inferact.rl.networks import ModelParams, ObservationEncoder, make_inference_fn, make_ppo_networks, object_rows
from inferact.rl.normalizer import init_normalizer, normalize, normalizer_count, normalizer_variance, update_normalizer

SMALL = NetworkConfig(proprio_dim=5, ref_dim=3, num_slots=2, num_objects=4, embed_dim=6,
                      hidden_sizes=(16, 8), action_std=math.exp(-2.9))


def test_fixed_variance_log_prob_matches_hand_computation():
    nets = make_ppo_networks(SMALL, SMALL.observation_size, action_size=3)
    mean = jnp.array([0.1, -0.2, 0.3])
    action = jnp.array([0.15, -0.1, 0.2])
    s = math.exp(-2.9)
    hand = sum(-0.5 * ((a - m) / s) ** 2 - math.log(s) - 0.5 * math.log(2 * math.pi)
               for a, m in zip([0.15, -0.1, 0.2], [0.1, -0.2, 0.3]))
    assert float(nets.log_prob(mean, action)) == pytest.approx(hand, rel=1e-5)
    # Batched shapes sum only over the action axis; the variance is not a parameter.
    assert nets.log_prob(jnp.zeros((4, 7, 3)), jnp.ones((4, 7, 3))).shape == (4, 7)
    policy_params, _ = nets.init(jax.random.PRNGKey(0))
    names = jax.tree_util.tree_leaves(jax.tree_util.tree_map_with_path(lambda p, _: jax.tree_util.keystr(p), policy_params))
    assert not any("std" in n for n in names)


def test_object_rows_maps_empty_to_extra_row_and_ids_to_distinct_rows():
    rows = object_rows(jnp.array([-1.0, 0.0, 1.0, 2.0, 3.0, -1.0]), num_objects=4)
    assert rows.tolist() == [4, 0, 1, 2, 3, 4]


def test_scene_embedding_uses_empty_row_and_distinct_rows():
    enc = ObservationEncoder(SMALL)
    obs = jnp.zeros((1, SMALL.observation_size))
    variables = enc.init(jax.random.PRNGKey(1), obs, obs)
    table = variables["params"]["object_embed"]["embedding"]
    assert table.shape == (SMALL.num_objects + 1, SMALL.embed_dim)

    def slot_embedding(index):
        raw = obs.at[0, SMALL.flat_dim].set(index)  # slot 0's object index
        out = enc.apply(variables, obs, raw)[0]
        start = SMALL.flat_dim
        return out[start:start + SMALL.embed_dim]

    np.testing.assert_allclose(slot_embedding(-1.0), table[SMALL.num_objects])
    embeds = [np.asarray(slot_embedding(float(i))) for i in range(SMALL.num_objects)]
    for i, e in enumerate(embeds):
        np.testing.assert_allclose(e, table[i])
    for i in range(len(embeds)):
        for j in range(i + 1, len(embeds)):
            assert not np.allclose(embeds[i], embeds[j])
    # Encoder output: flat part + per slot (embedding + placement projection).
    assert enc.apply(variables, obs, obs).shape == (1, SMALL.flat_dim + SMALL.num_slots * 2 * SMALL.embed_dim)


def test_object_index_is_read_raw_not_normalised():
    nets = make_ppo_networks(SMALL, SMALL.observation_size, action_size=3)
    pi, v = nets.init(jax.random.PRNGKey(2))
    obs = jax.random.normal(jax.random.PRNGKey(3), (64, SMALL.observation_size))
    obs = obs.at[:, SMALL.flat_dim].set(2.0).at[:, SMALL.flat_dim + 4].set(-1.0)
    fresh = ModelParams(init_normalizer(SMALL.observation_size), pi, v)
    # A normaliser whose stats would move index 2.0 far away must not change the embedding row.
    skewed = update_normalizer(init_normalizer(SMALL.observation_size), obs * 10.0 + 7.0)
    enc = ObservationEncoder(SMALL)
    params = {"params": pi["encoder"]}
    a = enc.apply(params, normalize(fresh.normalizer, obs), obs)
    b = enc.apply(params, normalize(skewed, obs), obs)
    emb = slice(SMALL.flat_dim, SMALL.flat_dim + SMALL.embed_dim)
    np.testing.assert_allclose(a[:, emb], b[:, emb])
    assert not np.allclose(a[:, : SMALL.flat_dim], b[:, : SMALL.flat_dim])
    # The heads give the documented shapes.
    assert nets.policy_mean(fresh, obs).shape == (64, 3)
    np.testing.assert_allclose(make_inference_fn(nets)(fresh, obs), nets.policy_mean(fresh, obs))
    noisy = make_inference_fn(nets, deterministic=False)(fresh, obs, jax.random.PRNGKey(4))
    spread = np.std(np.asarray(noisy - nets.policy_mean(fresh, obs)))
    assert spread == pytest.approx(math.exp(-2.9), rel=0.2)
    assert nets.value_fn(fresh, obs).shape == (64,)


def test_toy_layout_without_slots_and_default_paper_layout():
    flat = NetworkConfig(proprio_dim=4, ref_dim=4, num_slots=0, hidden_sizes=(8,))
    nets = make_ppo_networks(flat, 8, 2)
    pi, v = nets.init(jax.random.PRNGKey(0))
    assert "object_embed" not in pi.get("encoder", {})
    assert nets.policy_mean(ModelParams(init_normalizer(8), pi, v), jnp.zeros((3, 8))).shape == (3, 2)
    paper = NetworkConfig()
    assert paper.observation_size == 125 + 127 + 4 and paper.hidden_sizes == (512, 256, 64)


def test_layout_mismatch_is_a_one_line_error():
    with pytest.raises(InferactError, match="observations of length"):
        make_ppo_networks(SMALL, SMALL.observation_size + 1, 3)
    with pytest.raises(InferactError, match="activation"):
        make_ppo_networks(NetworkConfig(activation="gelu2"), 256, 28)


def test_normaliser_matches_numpy_mean_and_var():
    rng = np.random.default_rng(0)
    a = rng.normal(3.0, 2.0, size=(7, 5, 4)).astype(np.float32)
    b = rng.normal(-1.0, 0.5, size=(13, 4)).astype(np.float32)
    state = update_normalizer(init_normalizer(4), jnp.asarray(a))
    state = update_normalizer(state, jnp.asarray(b))
    both = np.concatenate([a.reshape(-1, 4), b], axis=0).astype(np.float64)
    assert float(normalizer_count(state)) == both.shape[0]
    np.testing.assert_allclose(state.mean, both.mean(axis=0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(normalizer_variance(state), both.var(axis=0), rtol=1e-4)
    z = normalize(state, jnp.asarray(both, jnp.float32), clip=100.0)
    np.testing.assert_allclose(np.mean(np.asarray(z), axis=0), 0.0, atol=1e-4)
    np.testing.assert_allclose(np.std(np.asarray(z), axis=0), 1.0, rtol=1e-3)
    # Non-finite rows (a blown-up env) are left out of the statistics.
    poisoned = jnp.asarray(np.concatenate([b, [[np.nan, 1, 2, 3], [np.inf, 0, 0, 0]]]).astype(np.float32))
    clean = update_normalizer(init_normalizer(4), jnp.asarray(b))
    dirty = update_normalizer(init_normalizer(4), poisoned)
    assert float(normalizer_count(dirty)) == b.shape[0]
    np.testing.assert_allclose(dirty.mean, clean.mean, rtol=1e-6)
    np.testing.assert_allclose(dirty.summed_variance, clean.summed_variance, rtol=1e-5)
    # Before any update the normaliser is the identity; clipping applies.
    fresh = init_normalizer(4)
    np.testing.assert_allclose(normalize(fresh, jnp.array([1.0, -2.0, 9.0, -9.0]), clip=5.0), [1.0, -2.0, 5.0, -5.0])
