"""brax-backed pieces give the numbers our own code gave; where brax differs, the test says how.

The references below are the implementations inferact used before switching to
brax (the Chan et al. parallel merge of the observation normaliser) and ours that
stays (GAE in inferact.rl.ppo), run on the same fixed random inputs.
"""

import jax.numpy as jnp
import numpy as np
from brax.training.agents.ppo.losses import compute_gae as brax_gae

from inferact.rl.normalizer import init_normalizer, normalize, normalizer_count, normalizer_variance, update_normalizer
from inferact.rl.ppo import compute_gae


def _chan_update(count, mean, m2, batch):
    """inferact's previous normaliser update (non-finite rows dropped), in numpy float64."""
    x = batch.reshape(-1, mean.shape[-1]).astype(np.float64)
    x = x[np.all(np.isfinite(x), axis=-1)]
    n = x.shape[0]
    if n == 0:
        return count, mean, m2
    bm, bm2 = x.mean(axis=0), ((x - x.mean(axis=0)) ** 2).sum(axis=0)
    total = count + n
    delta = bm - mean
    return total, mean + delta * n / total, m2 + bm2 + delta ** 2 * count * n / total


def test_brax_normaliser_equals_the_previous_one_on_fixed_batches():
    rng = np.random.default_rng(7)
    state, ref = init_normalizer(6), (0, np.zeros(6), np.zeros(6))
    for i in range(5):
        batch = rng.normal(rng.uniform(-5, 5), rng.uniform(0.1, 3), size=(8, 3 + i, 6)).astype(np.float32)
        batch[0, 0, i] = np.nan if i % 2 else np.inf  # a blown-up env row
        batch[0, 1, 0] = 1e3 * i                      # an outlier kept
        state = update_normalizer(state, jnp.asarray(batch))
        ref = _chan_update(*ref, batch)
        assert float(normalizer_count(state)) == ref[0]
        np.testing.assert_allclose(np.asarray(state.mean), ref[1], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(np.asarray(normalizer_variance(state)), ref[2] / ref[0], rtol=1e-4, atol=1e-4)
    # A batch with no finite row leaves the statistics as they were.
    same = update_normalizer(state, jnp.full((4, 6), jnp.nan))
    np.testing.assert_array_equal(np.asarray(same.mean), np.asarray(state.mean))
    x = rng.normal(size=(10, 6)).astype(np.float32)
    want = np.clip((x - ref[1]) / np.maximum(np.sqrt(ref[2] / ref[0]), 1e-4), -5, 5)
    np.testing.assert_allclose(np.asarray(normalize(state, jnp.asarray(x))), want, rtol=1e-4, atol=1e-4)


def _gae_inputs(seed=0, t=32, b=16):
    rng = np.random.default_rng(seed)
    reward = rng.normal(size=(t, b)).astype(np.float32)
    values = rng.normal(size=(t, b)).astype(np.float32)
    bootstrap = rng.normal(size=(b,)).astype(np.float32)
    done = (rng.uniform(size=(t, b)) < 0.1).astype(np.float32)
    truncation = done * (rng.uniform(size=(t, b)) < 0.5)  # half of the ends are time limits
    return [jnp.asarray(a) for a in (reward, values, bootstrap, done, truncation)]


def test_brax_gae_value_targets_equal_ours_but_its_advantages_are_not_lambda_gae():
    reward, values, bootstrap, done, trunc = _gae_inputs()
    assert float(jnp.sum(trunc)) > 0 and float(jnp.sum(done - trunc)) > 0
    for lam in (0.95, 1.0):
        adv, ret = compute_gae(reward, values, bootstrap, done, trunc, 0.99, lam)
        vs, brax_adv = brax_gae(truncation=trunc, termination=done * (1 - trunc), rewards=reward, values=values,
                                bootstrap_value=bootstrap, lambda_=lam, discount=0.99)
        # Same truncation masking and episode cuts: the value targets agree.
        np.testing.assert_allclose(np.asarray(ret), np.asarray(vs), rtol=1e-5, atol=1e-5)
        if lam == 1.0:
            np.testing.assert_allclose(np.asarray(adv), np.asarray(brax_adv), rtol=1e-5, atol=1e-5)
        else:
            # brax's advantage is r + g * vs[t+1] - V[t], lambda only enters through vs, so it is
            # not the lambda-GAE advantage ours (and the paper's PPO) uses: keep ours.
            assert float(jnp.max(jnp.abs(adv - brax_adv))) > 1e-2
            np.testing.assert_allclose(np.asarray(brax_adv), np.asarray(
                (reward + 0.99 * (1 - done * (1 - trunc)) * jnp.concatenate([vs[1:], bootstrap[None]]) - values)
                * (1 - trunc)), rtol=1e-5, atol=1e-5)
