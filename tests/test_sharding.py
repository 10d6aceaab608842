"""Data-parallel PPO: 1 vs 2 (forced host) devices on the toy env, placements, checkpoints across
device counts, and device-count errors.

The 2-device runs happen in ONE subprocess with
``XLA_FLAGS=--xla_force_host_platform_device_count=2`` so this test process stays single-device;
it prints a JSON report that the tests below check.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _toy_config(env, **changes):
    from inferact.rl.config import smoke_config

    base = smoke_config(network=env.network_config(hidden_sizes=(32, 32), embed_dim=8, action_std=0.3),
                        learning_rate=3e-3, num_timesteps=32 * 16 * 24, log_interval=1,
                        checkpoint_interval=12)
    return base.replace(**changes)


def envs_per_device(array) -> list[int]:
    """Leading-axis length of each addressable shard of ``array``."""
    return [int(s.data.shape[0]) for s in array.addressable_shards]


def _worker(out_dir: str) -> None:
    """Runs under 2 forced CPU devices; writes report.json into out_dir."""
    import jax

    from inferact.errors import InferactError
    from inferact.rl import checkpoint as ckpt
    from inferact.rl import sharding
    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.ppo import init_train_state, make_training_iteration, train
    from toy_env import PointMassEnv

    assert len(jax.devices()) == 2, jax.devices()
    env = PointMassEnv(mode="still", num_slots=1)
    report = {}
    for name, devices in (("one", 1), ("two", None)):
        result = train(env, _toy_config(env, devices=devices))
        report[name] = [{k: m[k] for k in ("rollout/reward", "loss/value", "episode/return", "env/success")}
                        for m in result.metrics_history]

    cfg = _toy_config(env)
    nets = make_ppo_networks(cfg.network, env.observation_size, env.action_size, cfg.obs_clip)
    ts = init_train_state(env, nets, cfg)
    init_obs_shards = [list(s.data.shape) for s in ts.env_state.obs.addressable_shards]
    iteration = make_training_iteration(env, nets, cfg)
    after, _, _ = iteration(ts)  # donates ts
    report["placement"] = {
        "init_obs_shards": init_obs_shards,
        "obs_shards": [list(s.data.shape) for s in after.env_state.obs.addressable_shards],
        "obs_devices": sorted(str(s.device) for s in after.env_state.obs.addressable_shards),
        "env_data_shards": [envs_per_device(x) for x in jax.tree_util.tree_leaves(after.env_state.data)],
        "episode_shards": envs_per_device(after.episode.episode_return),
        "param_replicated": all(x.sharding.is_fully_replicated for x in jax.tree_util.tree_leaves(after.policy_params)),
        "opt_replicated": all(x.sharding.is_fully_replicated for x in jax.tree_util.tree_leaves(after.opt_state)),
        "rng_replicated": bool(after.rng.sharding.is_fully_replicated),
        "num_envs": cfg.num_envs,
    }
    # A state from a hook / checkpoint that lives on one device is re-placed, not rejected.
    single = jax.device_put(jax.device_get(after), jax.devices()[0])
    again, _, _ = iteration(single)
    report["placement"]["replaced_obs_shards"] = envs_per_device(again.env_state.obs)

    # Save on 2 devices, resume on 1: checkpoints are gathered host arrays.
    ck = Path(out_dir) / "ckpt"
    short = _toy_config(env, num_timesteps=32 * 16 * 12)
    saved = train(env, short, checkpoint_dir=ck).train_state
    latest = ckpt.latest_checkpoint(ck)
    template = init_train_state(env, nets, short.replace(devices=1))
    loaded = ckpt.load_checkpoint(latest, template)
    report["checkpoint"] = {
        "same_values": all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(
            jax.tree_util.tree_leaves(jax.device_get(saved)), jax.tree_util.tree_leaves(jax.device_get(loaded)))),
        "resharded_obs": envs_per_device(
            sharding.place_train_state(loaded, sharding.mesh_for_config(short)).env_state.obs),
    }
    resumed = train(env, short.replace(devices=1, num_timesteps=32 * 16 * 14), checkpoint_dir=ck, resume=True)
    report["checkpoint"]["resumed_step"] = int(resumed.train_state.step)
    report["checkpoint"]["resumed_reward"] = resumed.metrics_history[-1]["rollout/reward"]

    errors = {}
    for key, changes in (("too_many", {"devices": 3}), ("uneven", {"num_envs": 33, "num_minibatches": 3}),
                         ("minibatch", {"num_envs": 34, "unroll_length": 2, "num_minibatches": 4})):
        try:
            train(env, _toy_config(env, **changes))
            errors[key] = None
        except InferactError as exc:
            errors[key] = str(exc)
    report["errors"] = errors
    (Path(out_dir) / "report.json").write_text(json.dumps(report))


@pytest.fixture(scope="module")
def two_device_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("sharding")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu",
               JAX_COMPILATION_CACHE_DIR=os.environ.get("JAX_COMPILATION_CACHE_DIR", str(ROOT / ".cache" / "jax")))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, __file__, str(out)], env=env, cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads((out / "report.json").read_text())


def test_two_devices_learn_like_one(two_device_report):
    one, two = two_device_report["one"], two_device_report["two"]
    assert len(one) == len(two) == 24
    for curve in (one, two):
        assert all(np.isfinite(v) for m in curve for v in m.values()), curve
        rewards = np.array([m["rollout/reward"] for m in curve])
        assert rewards[-3:].mean() > rewards[:3].mean() + 0.2, rewards
    # Same env keys and placement-independent noise: the first rollout is the same program's
    # output on either device count; only the minibatch shuffles differ after that.
    assert two[0]["rollout/reward"] == pytest.approx(one[0]["rollout/reward"], abs=1e-5)
    r1 = np.array([m["rollout/reward"] for m in one])
    r2 = np.array([m["rollout/reward"] for m in two])
    assert abs(r1[-4:].mean() - r2[-4:].mean()) < 0.1, (r1, r2)
    assert np.corrcoef(r1, r2)[0, 1] > 0.8, (r1, r2)


def test_each_device_holds_half_the_envs(two_device_report):
    p = two_device_report["placement"]
    half = p["num_envs"] // 2
    assert [s[0] for s in p["init_obs_shards"]] == [half, half]
    assert [s[0] for s in p["obs_shards"]] == [half, half]
    assert len(set(p["obs_devices"])) == 2
    assert all(shards == [half, half] for shards in p["env_data_shards"]), p["env_data_shards"]
    assert p["episode_shards"] == [half, half]
    assert p["param_replicated"] and p["opt_replicated"] and p["rng_replicated"]
    assert p["replaced_obs_shards"] == [half, half]


def test_checkpoint_written_on_two_devices_resumes_on_one(two_device_report):
    c = two_device_report["checkpoint"]
    assert c["same_values"]
    assert c["resharded_obs"] == [16, 16]
    assert c["resumed_step"] == 14 and np.isfinite(c["resumed_reward"])


def test_device_count_errors_are_one_line(two_device_report):
    e = two_device_report["errors"]
    assert e["too_many"] and "2 cpu device(s) are visible" in e["too_many"]
    assert e["uneven"] and "num_envs=33 does not split over 2" in e["uneven"]
    assert e["minibatch"] and "holds 34 samples" in e["minibatch"]
    assert all("\n" not in msg for msg in e.values())


def test_single_device_process_rejects_more_devices_before_compile():
    from inferact.errors import InferactError
    from inferact.rl.config import PPOConfig
    from inferact.rl.ppo import train
    from toy_env import PointMassEnv

    env = PointMassEnv()
    with pytest.raises(InferactError, match="1 cpu device"):
        train(env, _toy_config(env, devices=2))
    with pytest.raises(InferactError, match="devices=0"):
        _toy_config(env, devices=0).validate()
    assert PPOConfig.from_dict(_toy_config(env, devices=1).to_dict()).devices == 1


if __name__ == "__main__":
    _worker(sys.argv[1])
