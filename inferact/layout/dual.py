"""The dual optimisation: PPO on the imitation controller and, from the same rollouts, the layout generator.

Per controller iteration (``inferact.rl.ppo.train`` with two hooks):

* inside the jitted iteration, ``rollout_extras_fn`` keeps per step only what the generator and the
  frame value network need: reward, done, contact c_t, the scored clip and reference frame, and the
  Eq. (3) target r_t + gamma V_hat(s_{t+1}) from the controller's critic;
* on the host, ``iteration_hook`` folds them into the window's contact-gated returns and the
  frame-value targets (both jitted, on the device); every ``frame_value_interval`` iterations it
  trains V_phi, relabels every reference frame (Eq. 4) and re-clusters the pose priors; every
  ``hold_steps`` control steps it scores the window's layouts (R = R_track - alpha ||q - q_bar||^2),
  takes a PPO step on pi_S and starts a new window: one fresh sample per env and slot, written
  into the envs with a reset at a random frame of the env's clip (env i holds clip i mod M).

The reset at a window's start keeps the previous layout's mid-episode state from being scored
against the new one. The first iteration of a run only starts the first window: its rollout ran
on the envs' initial, empty layouts. The generator's state (:class:`LayoutState`) is stored inside
every controller checkpoint (one folder, one rename: ``checkpoint.save_checkpoint``'s extras), with
the env state holding the window's layouts and in-flight episodes, so a resumed run continues the
same window and its metrics equal an uninterrupted run's at every iteration. With
``ppo.checkpoint_env_state=false`` (a GPU's 8192 envs are too large to carry between machines) a resumed run
restores everything else (controller, optimiser, normaliser, generator, frame value, baselines, priors), leaves
its first iteration's rollout (on envs without the window's layouts) out, and then puts the window's layouts back
into freshly reset envs: the window goes on from what it had gathered (``DualLoop.restore_window``). Checkpoints written
before that (the state was in ``layout_checkpoints/``) are refused with a one-line error.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from ablations.variants import Variant, get_variant
from inferact.errors import InferactError
from inferact.runs.atomic import atomic_write_json
from inferact.layout import contact_gate as cg
from inferact.layout import frame_value as fv
from inferact.layout import generator as gen
from inferact.layout import pose_prior as pp
from inferact.layout.config import LayoutConfig
from inferact.motion.motion import Motion
from inferact.rl import checkpoint as ckpt
from inferact.scene.seats import rest_points
from inferact.scene.types import Layout, ObjectSpec


@struct.dataclass
class LayoutState:
    """Everything of the generator side that a checkpoint must hold."""

    step: jax.Array
    """Controller iteration this state belongs to."""
    gen_params: dict
    gen_opt: optax.OptState
    fv_params: list
    fv_opt: optax.OptState
    targets: fv.FrameTargets
    baseline: jax.Array
    """(M, K) running mean generator return per motion and start-time bin (``generator.baseline_bins``)."""
    baseline_set: jax.Array
    """(M, K) 1 once the bin's baseline has a value."""
    prior_centres: jax.Array
    """(M, L, 3) pose priors (x, y, heading) per motion and slot."""
    prior_yaw_weight: jax.Array
    prior_height: jax.Array
    """(M, L) the support height each prior's frames need (``pose_prior.support_heights``; 0 where none)."""
    prior_count: jax.Array
    """(M,) int32 priors per motion (0: none yet)."""
    active_slots: jax.Array
    """(M,) int32 slots the generator fills (L from the pose clusters, else every slot)."""
    window_motion: jax.Array
    """(B,) clip each env's window belongs to."""
    window_ids: jax.Array
    window_u: jax.Array
    window_logp: jax.Array
    window_mask: jax.Array
    """(B, L) 1 for slots the window's sample filled."""
    window_bin: jax.Array
    """(B,) int32 start-time bin of each env's window (its first episode's start, as a share of the clip)."""
    acc: cg.ReturnAccumulator
    reward_sum: jax.Array
    """(B,) counted rewards of the window (for the learning curve's tracking score)."""
    window_steps: jax.Array
    started: jax.Array
    """1 once the current window's layouts are in the envs."""
    rng: jax.Array


@dataclass
class LayoutSetup:
    """Everything built from a config before anything compiles."""

    config: LayoutConfig
    variant: Variant
    motions: list[Motion]
    objects: tuple[ObjectSpec, ...]
    frame: gen.PlacementFrame
    features: np.ndarray
    """(F, D) pose features of every library row (clips concatenated)."""
    row_starts: np.ndarray
    poses: list[np.ndarray]
    upright: list[np.ndarray]
    kinematic_labels: list[np.ndarray]
    heights: list[np.ndarray]
    """Per motion, (T,) the support height each frame needs (``pose_prior.support_heights``)."""

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.motions]

    @property
    def shape(self) -> gen.GeneratorShape:
        return gen.GeneratorShape(len(self.motions), self.config.env.num_slots, len(self.objects))

    @property
    def prior_points(self) -> np.ndarray:
        """(N, 2) object-frame point of each object that the pose prior puts under the pelvis (of a sitting cluster,
        with ``prior.rest_by_pose``)."""
        prior = self.config.prior
        return rest_points(self.objects, prior.seat_depth, beds=prior.rest_by_pose)

    @property
    def lying_prior_points(self) -> np.ndarray | None:
        """(N, 2) the points a lying cluster's pelvis is compared with (support centres) with ``prior.rest_by_pose``;
        None: the same as :attr:`prior_points`."""
        return rest_points(self.objects, None) if self.config.prior.rest_by_pose else None

    def env(self, env_config=None, layouts: list[Layout] | None = None):
        from inferact.sim.backends import make_tracking_env

        layout = list(layouts) if layouts is not None else Layout(())
        return make_tracking_env(self.motions, self.objects, layout, env_config or self.config.env)


def setup(config: LayoutConfig) -> LayoutSetup:
    """Load and validate motions and objects (one-line errors, nothing compiled)."""
    from inferact.track.tracker import load_motion_spec

    config.validate()
    if not config.motions:
        raise InferactError("give at least one motion (--motion FILE or proc:sit:0.45)")
    return setup_motions(config, [load_motion_spec(s, config.fps, config.crop) for s in config.motions])


def setup_motions(config: LayoutConfig, motions: list[Motion]) -> LayoutSetup:
    """:func:`setup` for motions already loaded. The controller starts from the clips' mean pose, as the
    tracker of SUMMON in physics does (one initialisation for every Table 1 method)."""
    from inferact.motion.contact import estimate_contacts
    from inferact.track.tracker import with_pose_bias
    from inferact.scene.catalogue import load_objects

    objects = load_objects(config.objects)
    if config.ppo.network.num_objects != len(objects):
        raise InferactError(f"the controller network has {config.ppo.network.num_objects} object rows but the object set has "
                            f"{len(objects)}; build the config with resolve_config(config, num_objects)")
    names = [m.name for m in motions]
    if len(set(names)) != len(names):
        raise InferactError(f"motion names repeat ({names}); give each clip once")
    config = with_pose_bias(config, motions)
    # the search region: root positions of every frame only (no contact label, no ground truth)
    frame = gen.placement_frame([m.qpos[:, :2] for m in motions], config.generator)
    features = np.concatenate([fv.pose_features(m.qpos, m.body_pos) for m in motions])
    starts = np.concatenate([[0], np.cumsum([m.num_frames for m in motions])[:-1]]).astype(np.int32)
    poses, upright = zip(*[pp.pelvis_poses(m.qpos, m.body_pos) for m in motions])
    labels = [np.asarray(estimate_contacts(m).frames, bool) for m in motions]
    heights = [pp.support_heights(m.qpos, m.body_pos) for m in motions]
    return LayoutSetup(config, get_variant(config.variant), list(motions), objects, frame, features, starts,
                       list(poses), list(upright), labels, heights)


# ---- the pieces the hooks call ------------------------------------------------------------------

def make_extras_fn(config: LayoutConfig, row_starts: np.ndarray):
    """``rollout_extras_fn``: the per-step values the generator and V_phi need, (T, B) each."""
    starts = jnp.asarray(row_starts)
    scale, gamma = config.ppo.reward_scaling, config.ppo.discount

    def extras(rollout):
        t = rollout.transitions
        motion = t.info["scored_motion_id"]
        targets = fv.td_targets(scale * t.reward, rollout.values, rollout.bootstrap_value, t.done, t.truncation, gamma)
        return {
            "reward": t.reward, "done": t.done, "contact": t.metrics["contact"], "motion": motion,
            "rows": starts[motion] + t.info["ref_frame_index"], "targets": targets,
            "weight": 1.0 - t.metrics["nan_resets"],
        }

    return extras


def priors_for(st: LayoutSetup, labels: list[np.ndarray]) -> list[pp.PosePriors]:
    return [pp.cluster_contact_poses(st.poses[m], st.upright[m], labels[m], st.config.prior, st.heights[m])
            for m in range(len(st.motions))]


def active_slot_counts(counts: np.ndarray, num_slots: int) -> np.ndarray:
    """L per motion: the number of pose clusters (at most the env's slots), 1 while there is none."""
    return np.clip(np.asarray(counts), 1, num_slots).astype(np.int32)


def apply_priors(S: LayoutState, st: LayoutSetup, priors: list[pp.PosePriors]) -> LayoutState:
    """Store the priors; the number of clusters sets each motion's L (every variant: L is not placement
    guidance, and a variant without the prior term only drops the penalty)."""
    L = st.config.env.num_slots
    centres, weights, counts, heights = pp.prior_arrays(priors, L)
    active = active_slot_counts(counts, L)
    return S.replace(prior_centres=jnp.asarray(centres), prior_yaw_weight=jnp.asarray(weights),
                     prior_height=jnp.asarray(heights), prior_count=jnp.asarray(counts),
                     active_slots=jnp.asarray(active, jnp.int32))


def frame_value_curves(S: LayoutState, st: LayoutSetup) -> tuple[np.ndarray, np.ndarray]:
    feats = jnp.asarray(st.features)
    return (np.asarray(fv.frame_value(S.fv_params, feats, 1.0)), np.asarray(fv.frame_value(S.fv_params, feats, 0.0)))


def split_rows(st: LayoutSetup, values: np.ndarray) -> list[np.ndarray]:
    return [values[s:s + m.num_frames] for s, m in zip(st.row_starts, st.motions)]


def baseline_advantages(ret: jax.Array, group: jax.Array, baseline: jax.Array, baseline_set: jax.Array, rate: float,
                        normalize: bool = True):
    """Advantages of one window's returns ``ret`` (B,) against a running-mean baseline per group (``group`` (B,)
    indexes the flattened ``baseline`` (M, K)); a group's first window sets its baseline. ``normalize``: divided by
    the window's std (unit-std advantages), else in the return's own units (``generator.normalize_advantages``).
    Returns (advantages (B,), new baseline, new baseline_set), the last two shaped like ``baseline``."""
    shape = baseline.shape
    onehot = jax.nn.one_hot(group, baseline.size)
    n = jnp.sum(onehot, axis=0)
    mean = jnp.sum(onehot * ret[:, None], axis=0) / jnp.maximum(n, 1.0)
    old, old_set = baseline.reshape(-1), baseline_set.reshape(-1)
    base = jnp.where(old_set > 0, old, mean)
    adv = ret - base[group]
    if normalize:
        adv = adv / (jnp.std(adv) + 1e-6)
    new_base = jnp.where(n > 0, base + rate * (mean - base), old)
    return adv, new_base.reshape(shape), jnp.maximum(old_set, (n > 0).astype(jnp.float32)).reshape(shape)


def object_means(motion_onehot, ids, n_objects: int, values: dict) -> dict:
    """``object_windows`` (M, N): envs of the window per motion that drew object i in their first slot, and for each
    (B,) array of ``values`` its mean over those envs (0 where none drew it). Slot ids of -1 (empty) count nowhere."""
    drew = motion_onehot[:, :, None] * jax.nn.one_hot(ids, n_objects)[:, None, :]
    count = jnp.sum(drew, axis=0)
    out = {"object_windows": count}
    for key, value in values.items():
        out[key] = jnp.sum(drew * value[:, None, None], axis=0) / jnp.maximum(count, 1.0)
    return out


class DualLoop:
    """The jitted pieces of the generator side for one setup (built once per run)."""

    def __init__(self, st: LayoutSetup, env):
        self.st, self.env = st, env
        cfg, variant = st.config, st.variant
        self.cfg, self.variant = cfg, variant
        shape, gcfg = st.shape, cfg.generator
        gamma = cfg.ppo.discount
        B, M, L = cfg.ppo.num_envs, len(st.motions), cfg.env.num_slots
        K, n_objects = gcfg.baseline_bins, len(st.objects)
        self.gen_opt = gen.optimizer(gcfg)
        self.fv_opt, self._fv_train = fv.make_frame_value_trainer(cfg.frame_value.learning_rate, cfg.frame_value.steps)
        centre, half = jnp.asarray(st.frame.centre), jnp.asarray(st.frame.half_extent)
        support = jnp.asarray(st.prior_points)
        lying = st.lying_prior_points
        lying = None if lying is None else jnp.asarray(lying)
        object_heights = jnp.asarray([o.support_height for o in st.objects], jnp.float32)
        durations = env.library.duration
        env_motion = jnp.arange(B, dtype=jnp.int32) % M
        rsi = cfg.env.reference_state_init

        def absorb(S: LayoutState, ex: dict) -> LayoutState:
            counted = ex["motion"] == S.window_motion[None, :]
            acc = cg.accumulate(S.acc, ex["reward"], ex["done"], ex["contact"], counted, gamma, variant.use_contact_gate)
            targets = fv.add_targets(S.targets, ex["rows"], ex["contact"], ex["targets"], ex["weight"])
            reward_sum = S.reward_sum + jnp.sum(ex["reward"] * counted, axis=0)
            return S.replace(acc=acc, targets=targets, reward_sum=reward_sum, window_steps=S.window_steps + ex["reward"].shape[0])

        def reset_envs(k_reset, k_time, ids, u):
            """Every env reset at a random frame of its clip (frame 0 without RSI) with layout (ids, u): (envs, bins)."""
            q = gen.realise(u, env_motion, centre, half)
            if cfg.window_starts == "episode":  # the env's own draw: its first-frame share holds at window starts too
                times = jax.vmap(env.start_time)(jax.random.split(k_time, B), env_motion)
            else:
                times = jax.random.uniform(k_time, (B,)) * durations[env_motion] if rsi else jnp.zeros((B,))
            bins = jnp.clip(jnp.floor(times / jnp.maximum(durations[env_motion], 1e-6) * K), 0, K - 1).astype(jnp.int32)
            return jax.vmap(env.reset_to)(jax.random.split(k_reset, B), env_motion, times, ids, q), bins

        def start_window(S: LayoutState):
            rng, k_gen, k_reset, k_time = jax.random.split(S.rng, 4)
            ids, u, logp = gen.sample(S.gen_params, k_gen, env_motion, shape, gcfg)
            mask = (jnp.arange(L)[None, :] < S.active_slots[env_motion][:, None]).astype(jnp.float32)
            ids = jnp.where(mask > 0, ids, -1)
            fresh, bins = reset_envs(k_reset, k_time, ids, u)
            # keep the envs' own rng stream and step counters' dtypes: only the episode and layout change
            S = S.replace(rng=rng, window_motion=env_motion, window_ids=ids, window_u=u, window_logp=logp,
                          window_mask=mask, window_bin=bins, acc=cg.empty_accumulator(B), reward_sum=jnp.zeros((B,)),
                          window_steps=jnp.zeros((), jnp.int32), started=jnp.ones((), jnp.int32))
            return S, fresh

        def restore_window(S: LayoutState):
            """A run resumed from a checkpoint without the envs' state: the window's layouts put back into freshly
            reset envs, its episodes in flight at the checkpoint ended there (counted as an auto-reset's), so the
            window keeps what it had gathered and closes after its ``hold_steps`` as if never stopped. Its start-time
            bins stay those drawn at its start (the baseline's groups)."""
            rng, k_reset, k_time = jax.random.split(S.rng, 3)
            fresh, _ = reset_envs(k_reset, k_time, S.window_ids, S.window_u)
            return S.replace(rng=rng, acc=cg.close_episodes(S.acc, gamma, variant.use_contact_gate)), fresh

        def finish_window(S: LayoutState, env_steps):
            r_track, acc = cg.window_returns(S.acc, gamma, variant.use_contact_gate)
            q = gen.realise(S.window_u, S.window_motion, centre, half)
            centres_w = S.prior_centres[S.window_motion]
            if variant.prior_distance == "paper_eq5":
                d2 = pp.paper_eq5_sq_distance(q, centres_w)
            else:
                d2 = pp.prior_sq_distance(S.window_ids, q, centres_w, S.prior_yaw_weight[S.window_motion], support,
                                          cfg.prior.yaw_scale, lying, object_heights, S.prior_height[S.window_motion],
                                          cfg.prior.height_scale)
            has_prior = (jnp.arange(L)[None, :] < S.prior_count[S.window_motion][:, None]).astype(jnp.float32) * S.window_mask
            penalty = jnp.sum(d2 * has_prior, axis=-1) if variant.use_pose_prior else jnp.zeros((B,))
            ret = r_track - cfg.prior.alpha * penalty
            # running-mean baseline per motion and start-time bin (the first window of a bin sets it): where in
            # the clip a window starts changes its return far more than the layout does, and the start time is
            # drawn independently of the layout, so subtracting its bin's mean removes that variance without bias
            onehot = jax.nn.one_hot(S.window_motion, M)
            n_m = jnp.sum(onehot, axis=0)
            adv, new_base, new_set = baseline_advantages(ret, S.window_motion * K + S.window_bin, S.baseline, S.baseline_set,
                                                         gcfg.baseline_rate, gcfg.normalize_advantages)
            batch = {"motion": S.window_motion, "ids": S.window_ids, "u": S.window_u, "mask": S.window_mask,
                     "old_logp": jnp.sum(S.window_logp * S.window_mask, axis=-1), "adv": adv,
                     "entropy_coef": gen.entropy_coef_at(gcfg, env_steps)}

            params, opt_state, stats = gen.update(S.gen_params, S.gen_opt, batch, shape, gcfg, self.gen_opt)
            per_motion = lambda x: jnp.sum(onehot * x[:, None], axis=0) / jnp.maximum(n_m, 1.0)  # noqa: E731
            record = {
                "generator_return": per_motion(ret), "track_return": per_motion(r_track), "prior_penalty": per_motion(penalty),
                # the exploring rollouts' mean step reward on sampled layouts; the deterministic evaluation of the
                # most probable layout (curve points, summary) is "tracking_score"
                "window_tracking_score": jnp.sum(onehot * S.reward_sum[:, None], 0) / jnp.maximum(jnp.sum(onehot * acc.steps[:, None], 0), 1.0),
                "contact_rate": jnp.sum(onehot * acc.contact_steps[:, None], 0) / jnp.maximum(jnp.sum(onehot * acc.steps[:, None], 0), 1.0),
                "episodes": per_motion(acc.episodes),
                **stats,
                # per motion and slot-0 object (M, N): how often the window drew it and its mean gated tracking
                # return and prior penalty there, to see which objects the controller already does well on while
                # the generator moves (a diagnostic; the update above uses only the per-env returns)
                **object_means(onehot, S.window_ids[:, 0], n_objects, {"object_track_return": r_track,
                                                                      "object_prior_penalty": penalty}),
            }
            S = S.replace(gen_params=params, gen_opt=opt_state, baseline=new_base, baseline_set=new_set,
                          started=jnp.zeros((), jnp.int32))
            return S, record

        self.absorb = jax.jit(absorb)
        self.start_window = jax.jit(start_window)
        self.restore_window = jax.jit(restore_window)
        self.finish_window = jax.jit(finish_window)

    def init_state(self) -> LayoutState:
        st, cfg = self.st, self.cfg
        B, M, L = cfg.ppo.num_envs, len(st.motions), cfg.env.num_slots
        K = cfg.generator.baseline_bins
        key, _, k_fv = gen.generator_key(cfg.seed)
        gen_params = gen.initial_generator(st)
        fv_params = fv.init_frame_value(k_fv, st.features.shape[1], cfg.frame_value.hidden_sizes)
        z = lambda *s: jnp.zeros(s, jnp.float32)  # noqa: E731
        S = LayoutState(
            step=jnp.zeros((), jnp.int32), gen_params=gen_params, gen_opt=self.gen_opt.init(gen_params),
            fv_params=fv_params, fv_opt=self.fv_opt.init(fv_params), targets=fv.empty_targets(len(st.features)),
            baseline=z(M, K), baseline_set=z(M, K), prior_centres=z(M, L, 3), prior_yaw_weight=z(M, L), prior_height=z(M, L),
            prior_count=jnp.zeros((M,), jnp.int32), active_slots=jnp.asarray(active_slot_counts(np.zeros(M), L)),
            window_motion=jnp.zeros((B,), jnp.int32), window_ids=jnp.full((B, L), -1, jnp.int32), window_u=z(B, L, 3),
            window_logp=z(B, L), window_mask=z(B, L), window_bin=jnp.zeros((B,), jnp.int32), acc=cg.empty_accumulator(B), reward_sum=z(B),
            window_steps=jnp.zeros((), jnp.int32), started=jnp.zeros((), jnp.int32), rng=key,
        )
        if self.variant.label_source == "kinematic":
            S = apply_priors(S, st, priors_for(st, st.kinematic_labels))
        return jax.tree_util.tree_map(lambda x: jnp.array(x, copy=True), S)

    def train_frame_value(self, S: LayoutState) -> tuple[LayoutState, dict]:
        """One V_phi round, then fresh pseudo labels and (for frame-value labels) pose priors."""
        if float(jnp.sum(S.targets.counts)) <= 0:
            return S, {}
        params, opt_state, loss = self._fv_train(S.fv_params, S.fv_opt, jnp.asarray(self.st.features), S.targets)
        S = S.replace(fv_params=params, fv_opt=opt_state, targets=fv.decay_targets(S.targets, self.cfg.frame_value.decay))
        v1, v0 = frame_value_curves(S, self.st)
        labels = split_rows(self.st, fv.pseudo_labels(v1, v0))
        if self.variant.label_source == "frame_value":
            S = apply_priors(S, self.st, priors_for(self.st, labels))
        return S, {"frame_value/loss": float(loss), "frame_value/contact_fraction": float(np.mean(np.concatenate(labels)))}


# ---- the run -------------------------------------------------------------------------------------

CHECKPOINT_EXTRA = "layout"
"""Name of the :class:`LayoutState` inside a controller checkpoint folder."""
NEW_STATE_LEAVES = (".prior_height",)
"""LayoutState leaves added after checkpoints were written: recomputed with the priors (every
``frame_value_interval``), so a checkpoint without them resumes with the template's zeros until then."""


def check_resumable(run_dir: Path) -> None:
    """One-line error if the run's latest checkpoint holds no generator state (written before it was stored there)."""
    latest = ckpt.latest_checkpoint(run_dir / "checkpoints")
    if latest is not None and CHECKPOINT_EXTRA not in ckpt.checkpoint_extras(latest):
        raise InferactError(f"{latest} holds no layout generator state (it predates checkpoints that do), so the run "
                            f"cannot continue where it stopped; pass --force to start {run_dir} afresh")


def _append_jsonl(path: Path, record: dict) -> None:
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")


def _host(record: dict, names: list[str], objects: list[str]) -> dict:
    """A window record on the host: per-motion arrays as {motion: value}, per-(motion, object) ones (the
    ``object_*`` entries) as {motion: {object: value}} over the objects the window drew."""
    out = {}
    record = jax.device_get(record)
    drawn = np.asarray(record["object_windows"]) > 0 if "object_windows" in record else None
    for k, v in record.items():
        v = np.asarray(v)
        if v.ndim == 2:
            out[k] = {n: {o: float(x) for o, x, d in zip(objects, row, seen) if d}
                      for n, row, seen in zip(names, v, drawn)}
        else:
            out[k] = {n: float(x) for n, x in zip(names, v)} if v.ndim == 1 else float(v)
    return out


def train_layout(st: LayoutSetup, run_dir: Path, resume: bool = False, progress: bool = True,
                 hook_seconds: dict | None = None) -> dict:
    """Run (or continue) the dual optimisation in ``run_dir``; writes every output and returns the summary.

    ``hook_seconds`` (the bench's): a dict that collects, per part of the per-iteration hook (``absorb``,
    ``frame_value``, ``finish_window``, ``start_window``, ``curve``), ``[iteration, seconds]`` of every call, each
    waited for before the next; None (training) leaves the hook asynchronous."""
    from tqdm import tqdm

    from inferact.runs.tensorboard_log import write_events
    from inferact.layout import outputs
    from inferact.rl.ppo import train

    cfg = st.config
    if resume:
        check_resumable(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = run_dir / "metrics.jsonl"
    state_path = run_dir / "train_state.json"
    prior_time = json.loads(state_path.read_text()) if (resume and state_path.exists()) else {"train_seconds": 0.0}
    if not resume:
        for p in (metrics_path,):
            p.unlink(missing_ok=True)
    else:  # the iterations after the latest checkpoint are redone: drop their records
        from inferact.track.tracker import truncate_metrics

        prior_time["train_seconds"] = truncate_metrics(metrics_path, ckpt.latest_checkpoint(run_dir / "checkpoints"),
                                                       prior_time["train_seconds"])

    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.warm_start import warm_start_init_fn

    env = st.env()
    loop = DualLoop(st, env)
    S = loop.init_state()
    networks = make_ppo_networks(cfg.ppo.network, env.observation_size, env.action_size, cfg.ppo.obs_clip)
    evaluator = outputs.layout_evaluator(st, networks)  # curve points and the final summary share one program
    every = curve_interval(cfg)
    latest = ckpt.latest_checkpoint(run_dir / "checkpoints") if resume else None
    if latest is not None:  # the checkpoint train() continues from: the same window, mid-episode envs included
        S = ckpt.load_checkpoint(latest, S, extra=CHECKPOINT_EXTRA, new_leaves=NEW_STATE_LEAVES)
    # ppo.checkpoint_env_state=false: train() resumes on freshly reset envs that hold none of the window's layouts;
    # the first resumed iteration's rollout is left out of the window and its envs get the window's layouts back
    box = {"S": S, "restore": latest is not None and not ckpt.env_state_saved(latest) and bool(int(S.started))}
    names = st.names
    start = time.perf_counter()
    bar = tqdm(total=cfg.ppo.num_iterations, desc=f"layout:{cfg.variant}", unit="it", disable=not progress, dynamic_ncols=True)

    def timed(part: str, t0: float, S, step: int) -> None:
        if hook_seconds is not None:
            jax.block_until_ready(S)
            hook_seconds.setdefault(part, []).append([step, time.perf_counter() - t0])

    def hook(ts, extras, metrics):
        S = box["S"]
        step = int(ts.step)
        t0 = time.perf_counter()
        if box.pop("restore", False):
            S, fresh = loop.restore_window(S)
            zeros = jnp.zeros_like(ts.episode.episode_return)
            ts = ts.replace(env_state=fresh, episode=ts.episode.replace(episode_return=zeros, length=jnp.zeros_like(zeros)))
            timed("restore_window", t0, (S, ts), step)
        elif int(S.started):
            S = loop.absorb(S, extras)
            timed("absorb", t0, S, step)
        if step % cfg.frame_value_interval == 0:
            t0 = time.perf_counter()
            S, fv_stats = loop.train_frame_value(S)
            if fv_stats:
                _append_jsonl(metrics_path, {"kind": "frame_value", "iteration": step, **fv_stats})
            timed("frame_value", t0, S, step)
        if int(S.started) and int(S.window_steps) >= cfg.hold_steps:
            t0 = time.perf_counter()
            S, record = loop.finish_window(S, jnp.float32(step * cfg.ppo.batch_size))
            rec = {"kind": "window", "iteration": step, "env_steps": step * cfg.ppo.batch_size,
                   "train_seconds": prior_time["train_seconds"] + time.perf_counter() - start,
                   **_host(record, names, [o.name for o in st.objects]), **outputs.top_objects(S, st)}
            _append_jsonl(metrics_path, rec)
            bar.set_postfix({"R": f"{np.mean(list(rec['generator_return'].values())):.3f}",
                             "top": f"{next(iter(rec['top_object_prob'].values())):.2f}"})
            timed("finish_window", t0, S, step)
        if not int(S.started):
            t0 = time.perf_counter()
            S, fresh = loop.start_window(S)
            zeros = jnp.zeros_like(ts.episode.episode_return)
            ts = ts.replace(env_state=fresh, episode=ts.episode.replace(episode_return=zeros, length=jnp.zeros_like(zeros)))
            timed("start_window", t0, (S, ts), step)
        if every and step > 0 and step % every == 0:
            t0 = time.perf_counter()
            _append_jsonl(metrics_path, {**outputs.curve_point(S, st, evaluator, ts.model_params, step),
                                         "env_steps": step * cfg.ppo.batch_size,
                                         "train_seconds": prior_time["train_seconds"] + time.perf_counter() - start})
            # the event file is rebuilt whole from metrics.jsonl: at curve points (and at the end), not every window
            write_events(run_dir, outputs.read_jsonl(metrics_path), cfg.ppo.batch_size)
            timed("curve", t0, S, step)
        box["S"] = S
        return ts

    def progress_fn(env_steps: int, metrics: dict) -> None:
        _append_jsonl(metrics_path, {"kind": "train", "env_steps": env_steps,
                                     "train_seconds": prior_time["train_seconds"] + time.perf_counter() - start, **metrics})
        bar.n = int(metrics["iteration"])
        bar.refresh()

    result = train(env, cfg.ppo, progress_fn=progress_fn, checkpoint_dir=run_dir / "checkpoints", resume=resume,
                   rollout_extras_fn=make_extras_fn(cfg, st.row_starts), iteration_hook=hook,
                   checkpoint_extras_fn=lambda ts: {CHECKPOINT_EXTRA: box["S"].replace(step=ts.step)},
                   init_fn=warm_start_init_fn(env, networks, cfg.warm_start, cfg.ppo, partial(_append_jsonl, metrics_path)))
    bar.close()
    iteration = int(jax.device_get(result.train_state.step))
    train_seconds = prior_time["train_seconds"] + time.perf_counter() - start
    atomic_write_json(state_path, {"train_seconds": train_seconds, "iteration": iteration})
    return outputs.write_outputs(st, run_dir, box["S"], result.networks, result.params, iteration, train_seconds,
                                 finished=iteration >= cfg.ppo.num_iterations, evaluator=evaluator)


def curve_interval(config: LayoutConfig) -> int:
    """Controller iterations between two ablation-curve points (0: no curve)."""
    if config.curve_interval:
        return config.curve_interval
    if not config.curve_points:
        return 0
    return max(1, config.ppo.num_iterations // config.curve_points)


def config_to_dict(config: LayoutConfig) -> dict:
    """A run folder's ``config.json`` content."""
    from inferact.runs.overrides import config_to_dict as to_dict

    return to_dict(config)


def config_from_dict(d: dict) -> LayoutConfig:
    """Inverse of :func:`config_to_dict` (a run folder's ``config.json``)."""
    from inferact.eval.tracking import EvalConfig
    from inferact.layout.config import FrameValueConfig, GeneratorConfig, PriorConfig
    from inferact.rl.config import PPOConfig, WarmStartConfig
    from inferact.runs.run_kind import without_kind
    from inferact.sim.config import env_config_from_dict

    d = without_kind(d)
    env = env_config_from_dict(d.pop("env"))
    g, f = dict(d.pop("generator")), dict(d.pop("frame_value"))
    g["hidden_sizes"], f["hidden_sizes"] = tuple(g["hidden_sizes"]), tuple(f["hidden_sizes"])
    return LayoutConfig(**{**d, "motions": tuple(d["motions"]), "ppo": PPOConfig.from_dict(d.pop("ppo")),
                           "eval": EvalConfig(**d.pop("eval")), "prior": PriorConfig(**d.pop("prior")),
                           "warm_start": WarmStartConfig.from_dict(d.pop("warm_start", None))},
                        env=env, generator=GeneratorConfig(**g), frame_value=FrameValueConfig(**f))
