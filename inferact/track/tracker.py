"""Train and evaluate the motion-imitation controller on given clips and layouts.

One path from files to results: motion specs -> :class:`Motion` list -> per-clip layouts
(given, or implied by the motion) -> :class:`TrackingEnv` -> PPO -> run folder
(``config.json``, ``meta.json``, ``metrics.jsonl``, ``checkpoints/``, ``summary.json``,
``learning_curve.csv``). Everything user-facing is validated before anything compiles.
"""

from __future__ import annotations

import dataclasses
import json
import textwrap
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from inferact.errors import InferactError
from inferact.runs.atomic import atomic_savefig, atomic_write_json, atomic_write_text
from inferact.eval.tracking import EvalConfig, EvalReport, eval_env_config, evaluate
from inferact.runs.run_dir import run_caption
from inferact.runs.tensorboard_log import write_events
from inferact.motion.motion import Motion
from inferact.rl import checkpoint as ckpt
from inferact.rl.config import CPU_ENV, SMOKE_WARM_START, PPOConfig, WarmStartConfig, preset as ppo_preset
from inferact.scene.types import Layout, ObjectSpec
from inferact.sim.config import EnvConfig


@dataclass(frozen=True)
class TrackConfig:
    """A tracker run: which clips, which scenes, how long, how it is evaluated."""

    motions: tuple[str, ...] = ("proc:sit:0.45",)
    """Motion files (.npy ASE / .npz project) or procedural specs ``proc:KIND:HEIGHT[:SEED]``."""
    layout: str = "auto"
    """'auto': per clip, the object the motion implies (see inferact.scene.implied) or none;
    'none': flat ground; or a layout JSON file used for every clip."""
    crop: str = "auto"
    """'auto': crop real clips to their interaction window; 'none': whole clips."""
    fps: float = 30.0
    """Control rate the motions are resampled to."""
    preset: str = "smoke"
    """PPO preset: smoke (2-core CPU, minutes), cpu (real learning on a few cores, native backend) or paper (GPU scale)."""
    seed: int = 0
    """Seed of training (and of the run folder name)."""
    eval_interval: int = 20
    """Training iterations between evaluations for the learning curve (0: only at the end)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Tracking environment settings."""
    ppo: PPOConfig = field(default_factory=lambda: ppo_preset("smoke"))
    """PPO settings (filled from ``preset`` by :func:`resolve_config`)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Evaluation protocol."""
    warm_start: WarmStartConfig = field(default_factory=WarmStartConfig)
    """Fit of the fresh policy to the reference-PD controller before PPO (see inferact.rl.warm_start)."""


def resolve_config(config: TrackConfig) -> TrackConfig:
    """Fill PPO settings from the preset and apply seed/network sizes that depend on the run."""
    from inferact.scene.catalogue import builtin_objects

    ppo = ppo_preset(config.preset)
    env = config.env.resolved()
    if config.preset == "smoke":
        # On the 2-core CPU, XLA:CPU stalls (idle threads, never returns) executing a PPO
        # iteration of the MJX env at 32 envs; 4-8 envs run. The native backend's physics runs
        # outside XLA and takes 32.
        n = 32 if env.backend == "native" else 8
        ppo = ppo.replace(num_envs=n, unroll_length=8, num_minibatches=2, update_epochs=2, num_timesteps=n * 8 * 10)
        config = dataclasses.replace(config, warm_start=dataclasses.replace(config.warm_start, **SMOKE_WARM_START))
    if config.preset == "cpu":
        env = dataclasses.replace(env, **CPU_ENV)
    network = dataclasses.replace(ppo.network, num_slots=config.env.num_slots, num_objects=len(builtin_objects()))
    return dataclasses.replace(config, env=env, ppo=dataclasses.replace(ppo, seed=config.seed, network=network))


# ---- inputs --------------------------------------------------------------------------------------

def load_motion_spec(spec: str, fps: float, crop: str) -> Motion:
    """A motion from a file path or a ``proc:KIND:HEIGHT[:SEED]`` spec."""
    if spec.startswith("proc:"):
        from inferact.motion.procedural import synthesize

        parts = spec.split(":")
        if len(parts) not in (3, 4):
            raise InferactError(f"procedural motion spec {spec!r} must look like proc:sit:0.45 or proc:lie:0.2:3")
        try:
            height, seed = float(parts[2]), int(parts[3]) if len(parts) == 4 else 0
        except ValueError:
            raise InferactError(f"procedural motion spec {spec!r}: height must be a number and seed an integer") from None
        return synthesize(parts[1], height, seed=seed, fps=fps)
    from inferact.motion.load import load_motion

    if crop not in ("auto", "none"):
        raise InferactError(f"crop must be 'auto' or 'none', got {crop!r}")
    motion = load_motion(spec, fps=fps, crop="auto" if crop == "auto" else None)
    return motion


MIN_SUPPORT_FRAMES = 10
"""Fewer supported frames than this and a real clip gets no object (an empty layout)."""


def implied_clip_layout(motion: Motion, objects: tuple[ObjectSpec, ...]) -> Layout:
    """The layout a clip implies: ground truth for procedural clips, else the seat/bed under its contact frames."""
    from inferact.scene.implied import implied_layout
    from inferact.scene.ground_truth import layout_from_ground_truth

    if motion.layout:
        layout, _ = layout_from_ground_truth(motion, objects)
        return layout
    kind, frames = support_frames(motion)
    if frames.sum() >= MIN_SUPPORT_FRAMES:
        layout, _ = implied_layout(motion, frames, kind, objects)
        return layout
    return Layout(())


def pose_support_frames(motion: Motion) -> dict[str, np.ndarray]:
    """{'sit': mask, 'lie': mask}: the clip's supported frames (bool, per frame) in each support pose."""
    from inferact.motion.contact import estimate_contacts
    from inferact.motion.crop import POSE_LIE, POSE_SIT

    estimate = estimate_contacts(motion)
    # pose holds int labels, not names
    return {kind: estimate.frames & (np.asarray(estimate.pose) == label) for kind, label in (("sit", POSE_SIT), ("lie", POSE_LIE))}


def support_frames(motion: Motion, by_kind: dict[str, np.ndarray] | None = None) -> tuple[str, np.ndarray]:
    """('sit' or 'lie', bool mask of its frames): the support pose a clip's contact frames mostly hold
    (of ``by_kind``, :func:`pose_support_frames`' masks, when the caller has them already)."""
    by_kind = pose_support_frames(motion) if by_kind is None else by_kind
    # a lying clip sits on the edge first, so the pose with more supported frames names the object
    kind = max(by_kind, key=lambda k: int(by_kind[k].sum()))
    return kind, by_kind[kind]


def clip_layouts(config: TrackConfig, motions: list[Motion], objects: tuple[ObjectSpec, ...]) -> list[Layout]:
    if config.layout == "auto":
        return [implied_clip_layout(m, objects) for m in motions]
    if config.layout == "none":
        return [Layout(()) for _ in motions]
    from inferact.scene.layout_io import load_layout

    layout = load_layout(config.layout, objects=objects, max_slots=config.env.num_slots)
    return [layout for _ in motions]


@dataclass
class TrackerSetup:
    """Everything built from a config, before any compile."""

    config: TrackConfig
    motions: list[Motion]
    layouts: list[Layout]
    objects: tuple[ObjectSpec, ...]

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.motions]

    def env(self, env_config: EnvConfig | None = None):
        from inferact.sim.backends import make_tracking_env

        return make_tracking_env(self.motions, self.objects, list(self.layouts), env_config or self.config.env)


def setup(config: TrackConfig) -> TrackerSetup:
    from inferact.scene.catalogue import builtin_objects

    if not config.motions:
        raise InferactError("give at least one motion (--motion FILE or proc:sit:0.45)")
    objects = builtin_objects()
    motions = [load_motion_spec(s, config.fps, config.crop) for s in config.motions]
    names = [m.name for m in motions]
    if len(set(names)) != len(names):
        raise InferactError(f"motion names repeat ({names}); give each clip once")
    config = with_pose_bias(config, motions)
    # the scene encoder's slot count follows the env (after overrides such as env.num_slots=3)
    network = dataclasses.replace(config.ppo.network, num_slots=config.env.num_slots)
    config = dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, network=network))
    return TrackerSetup(config, motions, clip_layouts(config, motions, objects), objects)


def with_pose_bias(config, motions: list[Motion]):
    """Start the policy's mean action at the clips' mean pose (see NetworkConfig.action_bias_init).

    ``config``: any run config with a ``ppo`` field (tracker and layout runs both use this, so every
    Table 1 method and ablation curve starts from the same controller initialisation)."""
    from inferact.character import skeleton as sk

    hinges = np.concatenate([m.qpos[:, 7:] for m in motions])
    bias = np.clip(sk.target_to_action(np.clip(hinges.mean(0), sk.DOF_LOW, sk.DOF_HIGH)), -1.0, 1.0)
    network = dataclasses.replace(config.ppo.network, action_bias_init=tuple(round(float(b), 6) for b in bias))
    return dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, network=network))


# ---- training ------------------------------------------------------------------------------------

def _append_jsonl(path: Path, record: dict) -> None:
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def train_tracker(st: TrackerSetup, run_dir: Path, resume: bool = False, progress: bool = True) -> dict:
    """Train (or continue) the controller in ``run_dir`` and write metrics, checkpoints and the summary."""
    import jax
    from tqdm import tqdm

    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.ppo import train
    from inferact.rl.warm_start import warm_start_init_fn

    cfg = st.config
    run_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = run_dir / "metrics.jsonl"
    state_path = run_dir / "train_state.json"
    prior = json.loads(state_path.read_text()) if (resume and state_path.exists()) else {"train_seconds": 0.0}
    if not resume and metrics_path.exists():
        metrics_path.unlink()
    if resume:
        prior["train_seconds"] = truncate_metrics(metrics_path, ckpt.latest_checkpoint(run_dir / "checkpoints"),
                                                  prior["train_seconds"])
    env = st.env()
    eval_env = st.env(eval_env_config(cfg.env, cfg.eval))
    networks = make_ppo_networks(cfg.ppo.network, env.observation_size, env.action_size, cfg.ppo.obs_clip)
    bar = tqdm(total=cfg.ppo.num_iterations, desc="track", unit="it", disable=not progress, dynamic_ncols=True)
    start = time.perf_counter()
    last_eval = {"iteration": -1}

    def run_eval(env_steps: int, iteration: int, params) -> dict:
        report = evaluate(eval_env, networks, params, st.names, cfg.eval)
        rec = {"kind": "eval", "env_steps": env_steps, "iteration": iteration,
               "train_seconds": prior["train_seconds"] + time.perf_counter() - start, **report.to_dict()}
        _append_jsonl(metrics_path, rec)
        write_events(run_dir, read_jsonl(metrics_path))
        last_eval.update(iteration=iteration, report=report, record=rec)
        return rec

    def progress_fn(env_steps: int, metrics: dict) -> None:
        it = int(metrics["iteration"])
        rec = {"kind": "train", "env_steps": env_steps, "train_seconds": prior["train_seconds"] + time.perf_counter() - start, **metrics}
        if cfg.env.anneals_termination:
            rec["termination_scale"] = cfg.env.termination_scale(env_steps)
        _append_jsonl(metrics_path, rec)
        bar.n = it
        post = {"steps": f"{env_steps / 1e6:.1f}M", "sps": f"{metrics.get('samples_per_s', float('nan')):.0f}",
                "rew": f"{metrics.get('rollout/reward', metrics.get('env/reward', float('nan'))):.3f}"}
        if "report" in last_eval:
            post["succ"] = f"{last_eval['report'].success_rate:.2f}"
        bar.set_postfix(post)
        bar.refresh()

    def policy_params_fn(env_steps: int, params) -> None:
        it = env_steps // cfg.ppo.batch_size
        if cfg.eval_interval and it - last_eval["iteration"] >= cfg.eval_interval:
            run_eval(env_steps, it, params)

    result = train(env, cfg.ppo, progress_fn=progress_fn, checkpoint_dir=run_dir / "checkpoints", resume=resume,
                   policy_params_fn=policy_params_fn, iteration_hook=termination_hook(cfg.env, cfg.ppo.batch_size),
                   init_fn=warm_start_init_fn(env, networks, cfg.warm_start, cfg.ppo, partial(_append_jsonl, metrics_path)))
    bar.close()
    iteration = int(jax.device_get(result.train_state.step))
    env_steps = iteration * cfg.ppo.batch_size
    train_seconds = prior["train_seconds"] + time.perf_counter() - start
    atomic_write_json(state_path, {"train_seconds": train_seconds, "iteration": iteration})
    # the last iteration's periodic evaluation, when it had one, is the final one: one record per evaluation
    final = last_eval["record"] if last_eval["iteration"] == iteration else run_eval(env_steps, iteration, result.params)
    summary = make_summary(st, final, train_seconds)
    summary["finished"] = iteration >= cfg.ppo.num_iterations
    write_learning_curve(run_dir)
    atomic_write_json(run_dir / "summary.json", summary)  # last: its "finished" marks the run as done
    return summary


def termination_hook(env_config: EnvConfig, batch_size: int):
    """PPO iteration hook that sets every env's termination scale for the next iteration from the env
    steps done (``env.termination_scale_start`` annealed to 1); None when the bounds are fixed. The
    scale lives in the env state, so a checkpoint resumes it with the rest."""
    if not env_config.anneals_termination:
        return None

    def hook(ts, extras, metrics):
        import jax.numpy as jnp

        info = ts.env_state.info
        scale = env_config.termination_scale(int(ts.step) * batch_size)
        info = {**info, "termination_scale": jnp.full_like(info["termination_scale"], scale)}
        return ts.replace(env_state=ts.env_state.replace(info=info))

    return hook


def truncate_metrics(metrics_path: Path, checkpoint: Path | None, train_seconds: float) -> float:
    """Drop the metrics logged after ``checkpoint`` (a resumed run redoes those iterations); returns the train time so far.

    Without this, an interrupted run's last iterations would appear twice in metrics.jsonl and
    the learning curve. The train time is taken from the last record kept (train_state.json
    is written only at the end of a call). Every resume (tracker and layout runs) starts here, so a published
    evaluation-only checkpoint is refused here, before anything of the run folder is touched.
    """
    if checkpoint is not None:
        ckpt.check_trainable(checkpoint)
    records = read_jsonl(metrics_path)
    if not records:
        return train_seconds
    step = 0 if checkpoint is None else int(checkpoint.name.split("_")[1])
    # without a checkpoint the run starts afresh, warm start included
    kept = [r for r in records if int(r.get("iteration", 0)) <= step and (checkpoint is not None or r.get("kind") != "warm_start")]
    if len(kept) != len(records):
        atomic_write_text(metrics_path, "".join(json.dumps(r) + "\n" for r in kept))
    times = [r["train_seconds"] for r in kept if "train_seconds" in r]
    return max([train_seconds if checkpoint is not None else 0.0] + times)


def make_summary(st: TrackerSetup, final_eval: dict, train_seconds: float) -> dict:
    from inferact.runs.run_dir import device_string, git_state
    from inferact.scene.layout_io import layout_to_dict

    records = []
    for clip, layout in zip(final_eval["clips"], st.layouts):
        records.append({
            "motion": clip["motion"],
            "layout": layout_to_dict(layout),
            "success": clip["success_rate"],
            "tracking_score": clip["tracking_score"],
            "num_rollouts": len(clip["scores"]),
            "env_steps": final_eval["env_steps"],
            "train_minutes": train_seconds / 60.0,
        })
    return {
        "tracking_score": final_eval["tracking_score"],
        "success_rate": final_eval["success_rate"],
        "env_steps": final_eval["env_steps"],
        "train_minutes": train_seconds / 60.0,
        "device": device_string(),
        "commit": git_state().get("commit"),
        "clips": records,
    }


def write_learning_curve(run_dir: Path, out_dir: Path | None = None, caption: str | None = None) -> Path:
    """``learning_curve.csv`` (+ ``.png``, + the TensorBoard events): tracking score and success per clip vs env steps
    and vs wall minutes, from metrics.jsonl. ``out_dir``: the curve goes there instead (a published copy), and the
    run's TensorBoard events are left alone. ``caption``: the figure's footer (default: the run's own command,
    commit and machine, :func:`run_caption`)."""
    records = read_jsonl(run_dir / "metrics.jsonl")
    if out_dir is None:
        write_events(run_dir, records)
    caption = run_caption(run_dir) if caption is None else caption
    return write_eval_curve([r for r in records if r.get("kind") == "eval"], out_dir or run_dir, caption)


def write_eval_curve(evals: list[dict], out_dir: Path, caption: str = "") -> Path:
    """``out_dir/learning_curve.csv`` and ``.png`` from evaluation records (``env_steps``, ``train_seconds`` and
    ``clips``: per clip ``motion``, ``tracking_score``, ``success_rate``), as the tracker's metrics.jsonl holds them;
    ``caption`` (where the numbers come from) under the plots."""
    out_dir = Path(out_dir)
    path = out_dir / "learning_curve.csv"
    rows = ["env_steps,train_minutes,motion,tracking_score,success_rate"]
    for r in evals:
        for c in r["clips"]:
            rows.append(f"{r['env_steps']},{r['train_seconds'] / 60:.3f},{c['motion']},{c['tracking_score']:.4f},{c['success_rate']:.4f}")
    atomic_write_text(path, "\n".join(rows) + "\n")
    if evals:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # top row against env steps, bottom row against wall minutes of training
        fig, axes = plt.subplots(2, 2, figsize=(9, 6.4))
        for name in dict.fromkeys(c["motion"] for r in evals for c in r["clips"]):
            mine = [(r, c) for r in evals for c in r["clips"] if c["motion"] == name]
            style = {"label": name, "marker": "o" if len(mine) < 4 else None, "markersize": 4}  # a lone point is visible
            for row, xs in ((0, [r["env_steps"] / 1e6 for r, _ in mine]), (1, [r["train_seconds"] / 60 for r, _ in mine])):
                axes[row, 0].plot(xs, [c["tracking_score"] for _, c in mine], **style)
                axes[row, 1].plot(xs, [c["success_rate"] for _, c in mine], **style)
        for row, xlabel in ((0, "env steps (M)"), (1, "training minutes (wall)")):
            for a, t in zip(axes[row], ("tracking score", "success rate")):
                a.set_xlabel(xlabel), a.set_ylabel(t), a.set_ylim(0, 1.02), a.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        if caption:  # the command may be long: wrapped, in the space tight_layout leaves below the plots
            text = "\n".join(textwrap.fill(line, 160) for line in caption.splitlines())
            fig.text(0.01, 0.005, text, fontsize=6, va="bottom", family="monospace")
            fig.tight_layout(rect=(0, 0.012 * (text.count("\n") + 2), 1, 1))
        else:
            fig.tight_layout()
        atomic_savefig(fig, out_dir / "learning_curve.png", dpi=110)
        plt.close(fig)
    return path


def evaluate_run(run_dir: Path, eval_config: EvalConfig | None = None, backend: str | None = None) -> tuple[dict, EvalReport]:
    """Re-evaluate the latest checkpoint of a tracker run folder (on ``backend``, default the run's)."""
    from inferact.rl.networks import make_ppo_networks

    config_path = run_dir / "config.json"
    if not config_path.exists():
        raise InferactError(f"{run_dir} is not a tracker run folder (no config.json); train one with inferact track train")
    try:
        cfg = config_from_dict(json.loads(config_path.read_text(encoding="utf-8")))
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InferactError(f"{config_path} is not a tracker config ({type(exc).__name__}); pass a folder written by "
                            "inferact track train") from None
    latest = ckpt.latest_checkpoint(run_dir / "checkpoints")
    if latest is None:
        raise InferactError(f"{run_dir} has no checkpoint yet; train first (inferact track train ... --out {run_dir})")
    ckpt.verify_checkpoint(latest)  # a damaged checkpoint is refused before the env compiles
    if eval_config is not None:
        cfg = dataclasses.replace(cfg, eval=eval_config)
    trained_on = cfg.env.backend
    if backend is not None:
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, backend=backend).resolved())
    st = setup(cfg)
    eval_env = st.env(eval_env_config(cfg.env, cfg.eval))
    networks = make_ppo_networks(cfg.ppo.network, eval_env.observation_size, eval_env.action_size, cfg.ppo.obs_clip)
    params = ckpt.load_model_params(latest, networks)
    report = evaluate(eval_env, networks, params, st.names, cfg.eval)
    return {"checkpoint": str(latest), "trained_backend": trained_on, "backend": cfg.env.backend, **report.to_dict()}, report


def config_to_dict(config: TrackConfig) -> dict:
    """A run folder's ``config.json`` content."""
    from inferact.runs.overrides import config_to_dict as to_dict

    return to_dict(config)


def config_from_dict(d: dict) -> TrackConfig:
    """Inverse of :func:`config_to_dict` (a run folder's ``config.json``)."""
    from inferact.runs.run_kind import without_kind
    from inferact.sim.config import env_config_from_dict

    d = without_kind(d)
    env = env_config_from_dict(d.pop("env"))
    return TrackConfig(
        **{**d, "motions": tuple(d["motions"]), "ppo": PPOConfig.from_dict(d["ppo"]), "eval": EvalConfig(**d["eval"]),
           "warm_start": WarmStartConfig.from_dict(d.get("warm_start"))},
        env=env,
    )
