"""Checkpoints: resume gives the same next updates bit-for-bit; keep-k; mismatches are one-line errors."""

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.rl import checkpoint as ckpt
from inferact.rl.config import PPOConfig, smoke_config
from inferact.rl.networks import make_ppo_networks
from inferact.rl.ppo import init_train_state, train
from toy_env import PointMassEnv

ENV = PointMassEnv(mode="moving", num_slots=1, episode_length=20)


def _config(**changes):
    base = smoke_config(num_envs=16, unroll_length=8, num_minibatches=2, update_epochs=2,
                        num_timesteps=16 * 8 * 4, checkpoint_interval=2, keep_checkpoints=5, log_interval=1,
                        network=ENV.network_config(hidden_sizes=(16,), embed_dim=4, action_std=0.3))
    return base.replace(**changes)


def read_checkpoint_config(path: str | Path) -> PPOConfig:
    """The PPO config stored next to a checkpoint."""
    path = Path(path)
    try:
        return PPOConfig.from_dict(json.loads((path / "config.json").read_text()))
    except (OSError, ValueError) as exc:
        raise InferactError(f"cannot read {path / 'config.json'} ({exc}); point at a checkpoint folder written by inferact") from None


def _leaves(ts):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(jax.device_get(ts))]


def test_resume_gives_the_same_next_updates_bit_for_bit(tmp_path):
    cfg = _config()
    full = train(ENV, cfg, checkpoint_dir=tmp_path / "full")
    saved = ckpt.list_checkpoints(tmp_path / "full")
    assert [p.name for p in saved] == ["ckpt_0000000002", "ckpt_0000000004"]
    assert json.loads((saved[0] / "config.json").read_text())["num_envs"] == 16
    assert read_checkpoint_config(saved[0]) == cfg

    # Resume from the middle checkpoint only and finish the run.
    (tmp_path / "resumed").mkdir()
    shutil.copytree(saved[0], tmp_path / "resumed" / saved[0].name)
    resumed = train(ENV, cfg, checkpoint_dir=tmp_path / "resumed", resume=True)
    assert int(resumed.train_state.step) == 4
    assert len(resumed.metrics_history) == 2  # only iterations 3 and 4 ran
    a, b = _leaves(full.train_state), _leaves(resumed.train_state)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    for key in ("loss/policy", "loss/value", "rollout/reward"):
        assert full.metrics_history[-1][key] == resumed.metrics_history[-1][key]

    # The loaded state itself equals what was saved.
    nets = make_ppo_networks(cfg.network, ENV.observation_size, ENV.action_size)
    template = init_train_state(ENV, nets, cfg)
    loaded = ckpt.load_checkpoint(saved[-1], template)
    for x, y in zip(_leaves(loaded), a):
        assert np.array_equal(x, y)


def test_keep_latest_k_and_mismatch_errors(tmp_path):
    cfg = _config(num_envs=8)
    nets = make_ppo_networks(cfg.network, ENV.observation_size, ENV.action_size)
    ts = init_train_state(ENV, nets, cfg)
    for step in range(5):
        ckpt.save_checkpoint(tmp_path, ts.replace(step=ts.step + step), cfg, keep=2)
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == ["ckpt_0000000003", "ckpt_0000000004"]
    assert not list(tmp_path.glob(".tmp_*"))

    other = cfg.replace(network={"hidden_sizes": (8,)})
    other_nets = make_ppo_networks(other.network, ENV.observation_size, ENV.action_size)
    with pytest.raises(InferactError, match="config changed"):
        ckpt.load_checkpoint(ckpt.latest_checkpoint(tmp_path), init_train_state(ENV, other_nets, other))

    # Without the env state a checkpoint still loads; the template's envs are kept.
    path = ckpt.save_checkpoint(tmp_path / "noenv", ts, cfg, include_env_state=False)
    loaded = ckpt.load_checkpoint(path, ts)
    assert np.array_equal(np.asarray(loaded.env_state.obs), np.asarray(ts.env_state.obs))
    with pytest.raises(InferactError, match="cannot read checkpoint"):
        ckpt.load_checkpoint(tmp_path / "missing", ts)


def test_checkpoint_with_the_pre_brax_normaliser_loads(tmp_path):
    from inferact.rl.normalizer import normalizer_count, update_normalizer

    cfg = _config(num_envs=8)
    nets = make_ppo_networks(cfg.network, ENV.observation_size, ENV.action_size)
    ts = init_train_state(ENV, nets, cfg)
    obs = np.random.default_rng(0).normal(2.0, 3.0, size=(40, ENV.observation_size)).astype(np.float32)
    ts = ts.replace(normalizer=update_normalizer(ts.normalizer, obs))
    path = ckpt.save_checkpoint(tmp_path, ts, cfg)
    # Rewrite it as the old format stored it: count (float32), mean, m2.
    meta = json.loads((path / "manifest.json").read_text())
    arrays = dict(np.load(path / "state.npz"))
    old = [e for e in meta["leaves"] if not e["key"].startswith(".normalizer.") or e["key"] == ".normalizer.mean"]
    arrays["leaf_old_count"] = np.asarray(40.0, np.float32)
    arrays["leaf_old_m2"] = np.asarray(ts.normalizer.summed_variance)
    old += [{"key": ".normalizer.count", "name": "leaf_old_count", "shape": [], "dtype": "float32", "prng_key": False},
            {"key": ".normalizer.m2", "name": "leaf_old_m2", "shape": [ENV.observation_size], "dtype": "float32",
             "prng_key": False}]
    meta["leaves"] = old
    (path / "manifest.json").write_text(json.dumps(meta))
    np.savez(path / "state.npz", **arrays)
    loaded = ckpt.load_checkpoint(path, init_train_state(ENV, nets, cfg))
    assert float(normalizer_count(loaded.normalizer)) == 40.0
    for name in ("mean", "std", "summed_variance"):
        np.testing.assert_allclose(np.asarray(getattr(loaded.normalizer, name)),
                                   np.asarray(getattr(ts.normalizer, name)), rtol=1e-6)


def test_extras_are_saved_in_the_same_folder_and_loaded_by_name(tmp_path):
    """State kept outside the train state (the layout generator's) lives in the checkpoint folder itself, so
    it appears, and is pruned, together with the train state."""
    cfg = _config(num_envs=8)
    nets = make_ppo_networks(cfg.network, ENV.observation_size, ENV.action_size)
    ts = init_train_state(ENV, nets, cfg)
    extra = {"rng": jax.random.PRNGKey(3), "window": np.arange(6, dtype=np.float32).reshape(2, 3), "started": np.int32(1)}
    for step in range(3):
        path = ckpt.save_checkpoint(tmp_path, ts.replace(step=ts.step + step), cfg, keep=2, extras={"layout": extra})
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == ["ckpt_0000000001", "ckpt_0000000002"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt_0000000001", "ckpt_0000000002"]  # no .tmp_ left
    assert ckpt.checkpoint_extras(path) == ("layout",) and ckpt.verify_checkpoint(path) == path
    template = {"rng": jax.random.PRNGKey(0), "window": np.zeros((2, 3), np.float32), "started": np.int32(0)}
    loaded = ckpt.load_checkpoint(path, template, extra="layout")
    for key in extra:
        assert np.array_equal(np.asarray(loaded[key]), np.asarray(extra[key])), key
    assert int(ckpt.load_checkpoint(path, ts).step) == 2  # the train state loads as before
    # a leaf added to the extra's state after the checkpoint was written: refused unless named as new
    grown = {**template, "prior_height": np.full((2,), 7.0, np.float32)}
    with pytest.raises(InferactError, match="no value for \\['prior_height'\\]"):
        ckpt.load_checkpoint(path, grown, extra="layout")
    loaded = ckpt.load_checkpoint(path, grown, extra="layout", new_leaves=("['prior_height']",))
    assert np.array_equal(np.asarray(loaded["prior_height"]), [7.0, 7.0])
    assert np.array_equal(np.asarray(loaded["window"]), extra["window"])
    with pytest.raises(InferactError, match="holds no generator state"):
        ckpt.load_checkpoint(path, template, extra="generator")
    with pytest.raises(InferactError, match="config changed"):
        ckpt.load_checkpoint(path, {**template, "window": np.zeros((3, 3), np.float32)}, extra="layout")
    (path / "layout.npz").write_bytes((path / "layout.npz").read_bytes()[:40])  # damaged: refused before any env is built
    with pytest.raises(InferactError, match="damaged"):
        ckpt.verify_checkpoint(path)


def test_learning_rate_decays_by_env_steps_and_resumes_on_schedule(tmp_path):
    lr0, lr1 = 1e-3, 1e-4
    cfg = _config(learning_rate=lr0, learning_rate_end=lr1, learning_rate_decay_timesteps=16 * 8 * 2)
    full = train(ENV, cfg, checkpoint_dir=tmp_path / "full")
    # logged after iterations 1..4: halfway, then the end value, kept
    assert [m["learning_rate"] for m in full.metrics_history] == pytest.approx([0.5 * (lr0 + lr1), lr1, lr1, lr1])
    constant = train(ENV, cfg.replace(learning_rate_end=None))
    assert [m["learning_rate"] for m in constant.metrics_history] == pytest.approx([lr0] * 4)
    # the schedule reaches the updates, not only the log
    assert not all(np.array_equal(x, y) for x, y in zip(_leaves(full.train_state.policy_params),
                                                           _leaves(constant.train_state.policy_params)))
    # its step count is in the optimiser state, so a resumed run continues on schedule, bit for bit
    saved = ckpt.list_checkpoints(tmp_path / "full")[0]
    (tmp_path / "resumed").mkdir()
    shutil.copytree(saved, tmp_path / "resumed" / saved.name)
    resumed = train(ENV, cfg, checkpoint_dir=tmp_path / "resumed", resume=True)
    assert [m["learning_rate"] for m in resumed.metrics_history] == pytest.approx([lr1, lr1])
    for x, y in zip(_leaves(full.train_state), _leaves(resumed.train_state)):
        assert np.array_equal(x, y)


def test_a_checkpoint_from_before_the_penetration_metrics_resumes(tmp_path, monkeypatch):
    """Env-state metrics added later (``checkpoint.NEW_METRICS``) are a step's outputs: a checkpoint without them
    loads with the template's values; any other missing leaf is still refused."""
    cfg = _config(num_envs=8)
    nets = make_ppo_networks(cfg.network, ENV.observation_size, ENV.action_size)
    ts = init_train_state(ENV, nets, cfg)
    path = ckpt.save_checkpoint(tmp_path, ts, cfg)
    meta = json.loads((path / "manifest.json").read_text())
    meta["leaves"] = [e for e in meta["leaves"] if e["key"] != ".env_state.metrics['success']"]
    (path / "manifest.json").write_text(json.dumps(meta))
    with pytest.raises(InferactError, match="has no value for .env_state.metrics"):
        ckpt.load_checkpoint(path, ts)
    monkeypatch.setattr(ckpt, "NEW_METRICS", ("success",))
    loaded = ckpt.load_checkpoint(path, ts)
    assert int(loaded.step) == int(ts.step)
    np.testing.assert_array_equal(np.asarray(loaded.env_state.metrics["success"]), np.asarray(ts.env_state.metrics["success"]))
