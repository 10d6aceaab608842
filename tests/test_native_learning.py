"""Real learning on the native MuJoCo backend in about three minutes on 2 cores.

The clip is the first 2.5 s of the procedural sit (stand, then start lowering onto the
chair's front edge), with its ground-truth chair. The tracker trains a small policy for a
fixed number of PPO iterations and must beat the untrained policy's evaluated tracking
score (same deterministic evaluation as everywhere: 4 perturbed rollouts, r_t = 0 after
an early termination) by a clear margin.
Measured on the 2-core machine: see LEARNING_MARGIN below.
"""

import dataclasses

import jax
import pytest

from inferact.eval.tracking import EvalConfig, eval_env_config, evaluate
from inferact.motion.crop import crop_time
from inferact.rl.networks import make_ppo_networks
from inferact.rl.tracker import TrackConfig, implied_clip_layout, load_motion_spec, resolve_config, setup, train_tracker

LEARNING_MARGIN = 0.1
"""The trained policy's tracking score must exceed the untrained one's by this much."""

PPO = [
    ("num_envs", 64), ("unroll_length", 16), ("num_minibatches", 4), ("update_epochs", 4),
    ("learning_rate", 1e-3), ("num_timesteps", 64 * 16 * 40), ("log_interval", 10), ("checkpoint_interval", 40),
]


@pytest.mark.slow
def test_tracker_learns_on_the_native_backend(tmp_path):
    cfg = resolve_config(TrackConfig(motions=("proc:sit:0.45",), preset="smoke", eval_interval=0,
                                     eval=EvalConfig(num_rollouts=4)))
    assert cfg.env.backend == "native"  # the CPU default
    network = dataclasses.replace(cfg.ppo.network, hidden_sizes=(128, 64))
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, network=network, **dict(PPO)))
    st = setup(cfg)
    clip = crop_time(load_motion_spec("proc:sit:0.45", cfg.fps, "none"), 0.0, 2.5)
    st = dataclasses.replace(st, motions=[clip], layouts=[implied_clip_layout(load_motion_spec("proc:sit:0.45", cfg.fps, "none"), st.objects)])
    eval_env = st.env(eval_env_config(cfg.env, cfg.eval))
    networks = make_ppo_networks(cfg.ppo.network, eval_env.observation_size, eval_env.action_size, cfg.ppo.obs_clip)
    policy, value = networks.init(jax.random.PRNGKey(cfg.ppo.seed))
    from inferact.rl.networks import ModelParams
    from inferact.rl.normalizer import init_normalizer

    untrained = evaluate(eval_env, networks, ModelParams(init_normalizer(networks.observation_size), policy, value),
                         st.names, cfg.eval).tracking_score
    summary = train_tracker(st, tmp_path / "run", progress=False)
    trained = summary["tracking_score"]
    print(f"untrained {untrained:.3f} -> trained {trained:.3f} after {summary['env_steps']} env steps, "
          f"{summary['train_minutes']:.1f} min")
    assert trained > untrained + LEARNING_MARGIN, (untrained, trained)
