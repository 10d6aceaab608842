"""One deterministic rollout of a trained controller, kept step by step (for recordings and videos).

Unlike :func:`inferact.eval.tracking.evaluate` (perturbed starts, only sums), this starts at
frame 0 of a clip with no perturbation, takes the policy's mean action and keeps per step the
simulated qpos, the scored reference frame, every reward term and the contact flag. The
rollout stops at the first done step (a fall or the clip's end); steps after it are dropped,
since the env's auto-reset has already replaced the state.

``load_controller`` reads a trained run folder (tracker, summon-physics, or layout run).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inferact.errors import InferactError
from inferact.runs.run_kind import run_kind
from inferact.scene.types import Layout

STEP_KEYS = ("reward", "contact", "max_body_error", "fell", "terminated")


@dataclass
class Trajectory:
    """A simulated rollout next to its reference (rows at the control rate ``fps``)."""

    motion: str
    fps: float
    qpos: np.ndarray
    """(T, 35) simulated qpos: row 0 the initial state, row t the state after step t."""
    ref_qpos: np.ndarray
    """(T, 35) the reference frame each row is scored against."""
    terms: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-step values (T - 1,): reward terms ``r_*``, ``reward``, ``contact``, ``max_body_error``, ..."""
    layout: Layout = field(default_factory=lambda: Layout(()))
    """The objects the rollout ran among."""

    @property
    def num_frames(self) -> int:
        return len(self.qpos)

    def save(self, path: str | Path) -> Path:
        from inferact.scene.layout_io import layout_to_dict

        from inferact.runs.atomic import atomic_path

        path = Path(path)
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, motion=self.motion, fps=self.fps, qpos=self.qpos, ref_qpos=self.ref_qpos,
                                layout=json.dumps(layout_to_dict(self.layout)),
                                **{f"term_{k}": v for k, v in self.terms.items()})
        return path

    @staticmethod
    def load(path: str | Path) -> "Trajectory":
        from inferact.scene.layout_io import layout_from_dict

        path = Path(path)
        if not path.is_file():
            raise InferactError(f"trajectory {path} does not exist; write it with `inferact suite media RUN_DIR`")
        with np.load(path, allow_pickle=False) as d:
            terms = {k[5:]: np.asarray(d[k]) for k in d.files if k.startswith("term_")}
            return Trajectory(str(d["motion"]), float(d["fps"]), np.asarray(d["qpos"]), np.asarray(d["ref_qpos"]), terms,
                              layout_from_dict(json.loads(str(d["layout"]))))


def make_trajectory_fn(env, networks, num_steps: int):
    """Jitted ``(params, motion_id) -> (qpos (S+1, 35), frame (S+1,), metrics {k: (S,)}, alive (S,))`` from frame 0."""
    import jax
    import jax.numpy as jnp

    def run(params, motion_id):
        state = env.reset_to(jax.random.PRNGKey(0), motion_id, 0.0)

        def body(carry, _):
            state, alive = carry
            nxt = env.step(state, networks.policy_mean(params, state.obs))
            out = {k: nxt.metrics[k] for k in nxt.metrics}
            return (nxt, alive * (1.0 - nxt.done)), (nxt.data.qpos, nxt.info["ref_frame_index"], out, alive, nxt.done)

        (_, _), (qpos, frames, metrics, alive, done) = jax.lax.scan(body, (state, jnp.float32(1.0)), None, length=num_steps)
        qpos = jnp.concatenate([state.data.qpos[None], qpos])
        frames = jnp.concatenate([state.info["ref_frame_index"][None], frames])
        return qpos, frames, metrics, alive, done

    return jax.jit(run)


def rollout(env, networks, params, motion_id: int, ref_qpos: np.ndarray, name: str, layout: Layout) -> Trajectory:
    """The deterministic rollout of clip ``motion_id`` of ``env`` (an env without start noise)."""
    import jax

    from inferact.sim.config import clip_control_steps

    steps = clip_control_steps(float(np.asarray(env.library.duration)[motion_id]), env.dt)
    qpos, frames, metrics, alive, done = jax.device_get(make_trajectory_fn(env, networks, steps)(params, motion_id))
    alive, done = np.asarray(alive) > 0, np.asarray(done) > 0
    # steps while alive; a done step's state is already the auto-reset one, so its row is dropped
    n = int(np.sum(alive & ~done))
    n_steps = int(np.sum(alive))
    frames = np.clip(np.asarray(frames[: n + 1]), 0, len(ref_qpos) - 1)
    terms = {k: np.asarray(v[:n_steps], np.float32) for k, v in metrics.items()}
    return Trajectory(name, 1.0 / env.dt, np.asarray(qpos[: n + 1], np.float64), np.asarray(ref_qpos)[frames], terms, layout)


def _quiet_eval(config, evaluation=None):
    """The evaluation's env config; without its start noise unless ``evaluation`` (an EvalConfig) is given."""
    from inferact.eval.tracking import EvalConfig, eval_env_config

    return eval_env_config(config, evaluation or EvalConfig(init_pos_noise=0.0, init_joint_noise=0.0))


def controller_dir(run_dir: str | Path) -> Path:
    """The folder holding a run's controller: a SUMMON-in-physics run's ``tracker/``, whose own ``config.json``
    (``kind: summon_physics``: motion, seed, layout; no PPO config) only says what the run is; else the run folder."""
    run_dir = Path(run_dir)
    if not (run_dir / "tracker" / "config.json").is_file():
        return run_dir
    try:
        top = json.loads((run_dir / "config.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return run_dir / "tracker"  # none (written before summon-physics had one) or unreadable: the tracker's
    return run_dir / "tracker" if not isinstance(top, dict) or "ppo" not in top else run_dir


def load_controller(run_dir: str | Path, evaluation=None):
    """(env without start noise, networks, params, names, motions, layouts) of a trained run folder.

    Accepts a tracker run, a SUMMON-in-physics run (its ``tracker/``) or a layout run (its most
    probable layouts, from ``generator.json``). With ``evaluation`` (an ``EvalConfig``) the env is the
    evaluation's, start noise included.
    """
    from inferact.rl import checkpoint as ckpt
    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.ppo import init_train_state

    run_dir = controller_dir(run_dir)
    config_path = run_dir / "config.json"
    if not config_path.is_file():
        raise InferactError(f"{run_dir} is not a trained run folder (no config.json); train it first")
    latest = ckpt.latest_checkpoint(run_dir / "checkpoints")
    if latest is None:
        raise InferactError(f"{run_dir} has no controller checkpoint yet; train (or resume) it first")
    d = json.loads(config_path.read_text())
    if run_kind(d) == "layout":
        from inferact.layout.dual import config_from_dict, setup
        from inferact.layout.outputs import most_probable_layouts

        cfg = config_from_dict(d)
        st = setup(cfg)
        gen_path = run_dir / "generator.json"
        if not gen_path.is_file():
            raise InferactError(f"{run_dir} has no generator.json; finish the layout run first")
        layouts = most_probable_layouts(json.loads(gen_path.read_text()))
        env = st.env(_quiet_eval(cfg.env, evaluation), layouts=layouts)
        train_env = st.env()
    else:
        from inferact.track.tracker import config_from_dict, setup

        cfg = config_from_dict(d)
        st = setup(cfg)
        layouts = list(st.layouts)
        env = st.env(_quiet_eval(cfg.env, evaluation))
        train_env = st.env()
    networks = make_ppo_networks(cfg.ppo.network, env.observation_size, env.action_size, cfg.ppo.obs_clip)
    ts = ckpt.load_checkpoint(latest, init_train_state(train_env, networks, cfg.ppo))
    return env, networks, ts.model_params, st.names, st.motions, layouts


def run_trajectories(run_dir: str | Path) -> list[Trajectory]:
    """One deterministic :class:`Trajectory` per clip of a trained run folder."""
    env, networks, params, names, motions, layouts = load_controller(run_dir)
    return [rollout(env, networks, params, i, m.qpos, n, layouts[i]) for i, (n, m) in enumerate(zip(names, motions))]


def with_layout(traj: Trajectory, layout: Layout) -> Trajectory:
    return dataclasses.replace(traj, layout=layout)
