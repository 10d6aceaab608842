"""The motion-tracking environment (playground style: pure reset/step for ONE env; vmap to batch).

:class:`TrackingEnvBase` holds everything but the physics, shared by both backends;
:class:`TrackingEnv` is its MJX backend (GPUs) and :class:`inferact.sim.native_env.NativeTrackingEnv`
the native MuJoCo one (CPUs). Pick one with :func:`inferact.sim.backends.make_tracking_env`.

Per env: a reference clip and time (reference state initialisation), a layout
(object id + x, y, yaw per slot, in ``info``) realised through mocap poses and
per-env box sizes/positions (see :mod:`inferact.sim.slots`), and the MJX state.

``step`` auto-resets: after a done step, ``obs``/``data`` and the episode fields of
``info`` (``motion_id``, ``ref_time``, ``step``, layout) belong to the next
episode, while ``reward``, ``done``, ``metrics``, ``info['truncation']`` and
``info['ref_frame_index']``/``info['scored_motion_id']`` describe the step that ended. A blown-up env (any
non-finite qpos, qvel, obs or reward) gets reward 0, is reset and is counted in
``metrics['nan_resets']``; NaN never reaches obs or reward because the reset
state is selected, not mixed in.

Timing: ``info['ref_time']`` is the reference time the current simulated state is
scored against; the observation's reference block s^R is the *next* frame
(``ref_time + dt``), the target the next action is rewarded for reaching.
Per-step ``metrics``: the six reward terms (``r_*``), ``reward``, ``contact`` (c_t:
any humanoid-object pair touching, signed distance < ``contact_distance``, in any physics substep),
``fell``, ``terminated``, ``truncated``, ``max_body_error`` (max over hands, feet,
head, pelvis, metres; the success test is max over an episode < 0.3 m), ``nan_resets``,
``penetration`` (the deepest humanoid-object contact, metres) and ``penetrated`` (the episode ended
because that exceeded ``env.max_penetration``).
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.library import MotionLibrary, build_library, frame_index, sample_frame
from inferact.scene.types import Layout, ObjectSpec
from inferact.sim import observation as ob
from inferact.sim.config import EnvConfig
from inferact.sim.reward import TERMS, tracking_reward
from inferact.sim.slots import (
    build_object_table,
    check_layout_values,
    layout_arrays,
    slot_features,
    slot_geometry,
)
from inferact.sim.state import State
from inferact.sim.world import build_world


_BODY = slice(1, 1 + sk.NUM_BODIES)  # MuJoCo body 0 is the world
_METRIC_IDS = np.array(sk.METRIC_BODY_IDS, np.int32)
_PELVIS, _HEAD = sk.BODY_NAMES.index("pelvis"), sk.BODY_NAMES.index("head")
_DOF_LOW = jnp.asarray(sk.DOF_LOW, jnp.float32)
_DOF_HIGH = jnp.asarray(sk.DOF_HIGH, jnp.float32)
METRIC_KEYS = tuple(f"r_{t}" for t in TERMS) + (
    "reward", "contact", "fell", "terminated", "truncated", "max_body_error", "nan_resets", "penetration", "penetrated",
)


def _contact_of(d: mjx.Data):
    impl = getattr(d, "_impl", None)
    return impl.contact if impl is not None and hasattr(impl, "contact") else d.contact


class TrackingEnvBase:
    """Humanoid + L object slots tracking reference clips; ``reset(rng)`` / ``step(state, action)`` are pure.

    Everything but the physics lives here, shared by both backends: reference state
    initialisation, observation, reward, termination, auto-reset, NaN handling and the
    metrics. A backend supplies ``_make_data`` (a simulator state and body positions from
    qpos/qvel and a layout), ``_advance`` (one control step of physics) and ``_place_mocaps``.
    """

    backend = "base"

    def __init__(
        self,
        motions: Sequence | MotionLibrary,
        objects: Sequence[ObjectSpec] = (),
        layout: Layout | Sequence[Layout] | None = None,
        config: EnvConfig = EnvConfig(),
    ):
        """``layout``: one layout for every clip, or one per clip (a sequence as long as ``motions``),
        in which case every episode uses its clip's layout (a multi-clip tracker, each clip with its scene)."""
        # everything a user can get wrong is checked here, before any JAX compile
        self.config = config
        self.library = motions if isinstance(motions, MotionLibrary) else build_library(motions)
        self.objects = build_object_table(objects, config.boxes_per_slot)
        per_motion = isinstance(layout, (list, tuple))
        if per_motion and len(layout) != self.library.num_motions:
            raise InferactError(f"got {len(layout)} layouts for {self.library.num_motions} motions; give one layout, or one per motion")
        layouts = list(layout) if per_motion else [layout]
        arrays = [layout_arrays(lay, self.objects, config.num_slots) for lay in layouts]
        # (M, L) / (M, L, 3) when each clip has its own layout, else None
        self.motion_layout_ids = jnp.asarray(np.stack([a[0] for a in arrays])) if per_motion else None
        self.motion_layout_q = jnp.asarray(np.stack([a[1] for a in arrays])) if per_motion else None
        self.default_layout_ids = jnp.asarray(arrays[0][0])
        self.default_layout_q = jnp.asarray(arrays[0][1])
        self.world = build_world(
            config.num_slots, self.objects.boxes_per_slot, tuple(config.object_contact_geoms),
            tuple(config.floor_contact_geoms), config.physics,
        )
        self.mj_model = self.world.model
        self._durations = self.library.duration
        if config.focus_start_prob > 0:
            if not config.focus_start_window:
                raise InferactError(f"env.focus_start_prob={config.focus_start_prob} needs env.focus_start_window=START_S,END_S "
                                    "(the clip time its starts fall in)")
            shortest = float(np.min(np.asarray(self.library.duration)))
            if config.focus_start_window[0] >= shortest:
                raise InferactError(f"env.focus_start_window={list(config.focus_start_window)} starts after the end of a "
                                    f"clip ({shortest:.2f} s); give times inside every clip")

    # ---- sizes -------------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return ob.observation_size(self.config.num_slots)

    @property
    def action_size(self) -> int:
        return sk.NUM_DOF

    @property
    def dt(self) -> float:
        """Control period in seconds."""
        return self.config.control_dt

    # ---- layout ------------------------------------------------------------------------------
    def _random_layout(self, rng: jax.Array) -> tuple[jnp.ndarray, jnp.ndarray]:
        L, r = self.config.num_slots, self.config.random_layout_radius
        k_id, k_xy, k_yaw = jax.random.split(rng, 3)
        ids = jax.random.randint(k_id, (L,), 0, max(self.objects.num_objects, 1))
        if self.objects.num_objects == 0:
            ids = jnp.full((L,), -1, jnp.int32)
        xy = jax.random.uniform(k_xy, (L, 2), minval=-r, maxval=r)
        yaw = jax.random.uniform(k_yaw, (L, 1), minval=-jnp.pi, maxval=jnp.pi)
        return ids.astype(jnp.int32), jnp.concatenate([xy, yaw], axis=-1)

    def set_layout(self, state: State, ids, placements) -> State:
        """Give env(s) a new layout (ids (L,) or (N, L); placements (L, 3) or (N, L, 3)), applied immediately.

        Pure and jittable; with concrete (host) arrays the values are validated first.
        """
        try:
            host = (np.asarray(ids), np.asarray(placements))
        except jax.errors.TracerArrayConversionError:
            host = None  # traced inside jit: values were checked where they were made
        if host is not None:
            check_layout_values(*host, self.objects, self.config.num_slots)
        ids = jnp.asarray(ids, jnp.int32)
        placements = jnp.asarray(placements, jnp.float32)
        if ids.ndim == 2:
            return jax.vmap(self.set_layout)(state, ids, placements)
        data = self._place_mocaps(state.data, ids, placements)
        obs = state.obs
        if self.config.num_slots:
            obs = obs.at[-ob.SLOT_DIM * self.config.num_slots:].set(slot_features(ids, placements))
        info = {**state.info, "layout_ids": ids, "layout_q": placements}
        return state.replace(data=data, obs=obs, info=info)

    # ---- reset -------------------------------------------------------------------------------
    def reset(self, rng: jax.Array) -> State:
        """A new episode at a random clip (and a random frame with reference state init) with the default layout."""
        return self._reset(rng, self.default_layout_ids, self.default_layout_q)

    def _reset(self, rng: jax.Array, ids: jnp.ndarray, q: jnp.ndarray, mask=None) -> State:
        rng, k_motion, k_time, k_layout = jax.random.split(rng, 4)
        if self.config.layout_mode == "random":
            ids, q = self._random_layout(k_layout)
        motion_id = jax.random.randint(k_motion, (), 0, self.library.num_motions)
        if self.motion_layout_ids is not None:
            ids, q = self.motion_layout_ids[motion_id], self.motion_layout_q[motion_id]
        return self.reset_to(rng, motion_id, self.start_time(k_time, motion_id), ids, q, mask)

    def start_time(self, k_time: jax.Array, motion_id) -> jnp.ndarray:
        """An episode's start time (seconds) in clip ``motion_id``: frame 0 without reference state init; with it, a
        uniform frame, or frame 0 / the focus window for the ``first_frame_start_prob`` / ``focus_start_prob`` shares."""
        if not self.config.reference_state_init:
            return jnp.float32(0.0)
        p_first, p_focus = self.config.first_frame_start_prob, self.config.focus_start_prob
        picks = p_first > 0 or p_focus > 0
        if picks:  # split only then: runs without them keep their random streams
            k_time, k_pick, *k_focus = jax.random.split(k_time, 3 if p_focus > 0 else 2)
        duration = self._durations[motion_id]
        time = jax.random.uniform(k_time, ()) * duration
        if picks:  # one draw picks frame 0 (p_first), the focus window (p_focus) or the uniform time
            u = jax.random.uniform(k_pick, ())
            if p_focus > 0:
                a, b = self.config.focus_start_window
                focus_time = jnp.minimum(jax.random.uniform(k_focus[0], (), minval=a, maxval=b), duration)
                time = jnp.where(u < p_first + p_focus, focus_time, time)
            time = jnp.where(u < p_first, 0.0, time)
        return time

    def reset_to(self, rng: jax.Array, motion_id, time_s, ids=None, placements=None, mask=None) -> State:
        """A new episode at ``time_s`` of clip ``motion_id`` (evaluation: time 0 of each clip), optional layout.

        ``mask`` (scalar bool, None = True) tells a backend whether this state will be used, so
        the native backend computes body positions only for envs that actually reset."""
        motion_id = jnp.asarray(motion_id, jnp.int32)
        if ids is None:
            ids = self.default_layout_ids if self.motion_layout_ids is None else self.motion_layout_ids[motion_id]
        if placements is None:
            placements = self.default_layout_q if self.motion_layout_q is None else self.motion_layout_q[motion_id]
        ids = jnp.asarray(ids, jnp.int32)
        q = jnp.asarray(placements, jnp.float32)
        time_s = jnp.asarray(time_s, jnp.float32)
        rng, k_pos, k_joint = jax.random.split(rng, 3)
        ref = sample_frame(self.library, motion_id, time_s)
        qpos = ref.qpos
        if self.config.init_pos_noise > 0:
            a = self.config.init_pos_noise
            qpos = qpos.at[:3].add(jax.random.uniform(k_pos, (3,), minval=-a, maxval=a))
        if self.config.init_joint_noise > 0:
            a = self.config.init_joint_noise
            qpos = qpos.at[7:].add(jax.random.uniform(k_joint, (sk.NUM_DOF,), minval=-a, maxval=a))
        qpos = qpos.at[7:].set(jnp.clip(qpos[7:], _DOF_LOW, _DOF_HIGH))
        d, body_pos = self._make_data(qpos, ref.qvel, ids, q, mask)  # body positions for the first observation
        ref_next = sample_frame(self.library, motion_id, time_s + self.dt)
        obs = ob.observation(qpos, ref.qvel, body_pos, ref_next.qpos, ref_next.qvel, ref_next.body_pos, slot_features(ids, q))
        zero = jnp.float32(0.0)
        info = {
            "rng": rng,
            "motion_id": motion_id,
            "ref_time": time_s,
            "step": jnp.int32(0),
            "layout_ids": ids,
            "layout_q": q,
            "truncation": zero,
            "ref_frame_index": frame_index(self.library, motion_id, time_s),
            "scored_motion_id": motion_id,
        }
        if self.config.anneals_termination:  # the trainer lowers it as training goes (tracker.termination_hook)
            info["termination_scale"] = jnp.float32(self.config.termination_scale_start)
        return State(d, obs, zero, zero, {k: zero for k in METRIC_KEYS}, info)

    # ---- step --------------------------------------------------------------------------------
    def step(self, state: State, action: jax.Array) -> State:
        cfg, info = self.config, state.info
        ids, q, motion_id = info["layout_ids"], info["layout_q"], info["motion_id"]
        target = (_DOF_HIGH + _DOF_LOW) / 2 + (_DOF_HIGH - _DOF_LOW) / 2 * jnp.clip(action, -1.0, 1.0)
        d, qpos, qvel, body_pos, touched, penetration = self._advance(state.data, ids, q, target)

        t = info["ref_time"] + self.dt
        ref = sample_frame(self.library, motion_id, t)
        reward, terms = tracking_reward(qpos, qvel, body_pos, ref.qpos, ref.qvel, ref.body_pos, cfg.reward)
        errors = jnp.linalg.norm(body_pos[_METRIC_IDS] - ref.body_pos[_METRIC_IDS], axis=-1)
        max_error = jnp.max(errors)
        scale = info.get("termination_scale", 1.0)
        fell = (body_pos[_PELVIS, 2] < ref.body_pos[_PELVIS, 2] - scale * cfg.fall_height) | (
            body_pos[_HEAD, 2] < ref.body_pos[_HEAD, 2] - scale * cfg.fall_height
        )
        steps = info["step"] + 1
        # a body held inside an object by soft contacts ends the episode (after the grace steps of a start)
        penetrated = (penetration > cfg.max_penetration) & (steps > cfg.penetration_grace_steps) \
            if cfg.max_penetration is not None else jnp.array(False)
        ref_next = sample_frame(self.library, motion_id, t + self.dt)
        obs = ob.observation(qpos, qvel, body_pos, ref_next.qpos, ref_next.qvel, ref_next.body_pos, slot_features(ids, q))

        bad = ~(jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel)) & jnp.all(jnp.isfinite(obs)) & jnp.isfinite(reward))
        terminated = (max_error > scale * cfg.termination_distance) | fell | penetrated | bad
        out_of_reference = t + self.dt > self._durations[motion_id] + 1e-4
        truncated = ((steps >= cfg.episode_length) | out_of_reference) & ~terminated
        done = terminated | truncated
        reward = jnp.where(bad, 0.0, reward)

        rng, k_reset = jax.random.split(info["rng"])
        fresh = self._reset(k_reset, ids, q, mask=done)
        pick = lambda new, old: jnp.where(done, new, old)  # noqa: E731
        data = jax.tree_util.tree_map(pick, fresh.data, d)
        f = lambda x: jnp.where(bad, 0.0, x).astype(jnp.float32)  # noqa: E731
        metrics = {f"r_{k}": f(v) for k, v in terms.items()}
        metrics.update(
            reward=reward.astype(jnp.float32), contact=f(touched), fell=f(fell), terminated=terminated.astype(jnp.float32),
            truncated=truncated.astype(jnp.float32), max_body_error=f(max_error), nan_resets=bad.astype(jnp.float32),
            penetration=f(penetration), penetrated=f(penetrated),
        )
        new_info = {
            "rng": rng,
            "motion_id": pick(fresh.info["motion_id"], motion_id),
            "ref_time": pick(fresh.info["ref_time"], t),
            "step": pick(jnp.int32(0), steps),
            "layout_ids": pick(fresh.info["layout_ids"], ids),
            "layout_q": pick(fresh.info["layout_q"], q),
            "truncation": truncated.astype(jnp.float32),
            "ref_frame_index": frame_index(self.library, motion_id, t),
            "scored_motion_id": motion_id,
        }
        if "termination_scale" in info:  # kept through resets: it follows training, not the episode
            new_info["termination_scale"] = info["termination_scale"]
        return State(data, pick(fresh.obs, obs), reward.astype(jnp.float32), done.astype(jnp.float32), metrics, new_info)


    # ---- backend hooks -------------------------------------------------------------------------
    def _make_data(self, qpos, qvel, ids, q, mask):
        """(simulator state, body positions (15, 3)) at qpos/qvel with layout ids/q."""
        raise NotImplementedError

    def _advance(self, data, ids, q, target):
        """One control step of physics toward PD targets ``target``: (data, qpos, qvel, body positions (15, 3),
        contact flag c_t over the substeps, the deepest humanoid-object penetration (metres, >= 0) in the last
        substep's contacts)."""
        raise NotImplementedError

    def _place_mocaps(self, data, ids, q):
        """``data`` with the slots' poses for layout ids/q (backends that keep them in the state)."""
        return data


class TrackingEnv(TrackingEnvBase):
    """The tracking env on MuJoCo MJX (JAX): one batched program per step, for GPUs."""

    backend = "mjx"

    def __init__(self, motions, objects=(), layout=None, config: EnvConfig = EnvConfig()):
        super().__init__(motions, objects, layout, config)
        self.mjx_model = mjx.put_model(self.mj_model, impl="jax")
        self._data0 = mjx.make_data(self.mjx_model, impl="jax")
        self._slot_geoms = jnp.asarray(self.world.slot_geom_ids.reshape(-1))
        self._slot_mocaps = jnp.asarray(self.world.slot_mocap_ids)
        self._object_geoms = jnp.asarray(self.world.slot_geom_ids.reshape(-1))

    def _env_model(self, ids: jnp.ndarray, q: jnp.ndarray) -> mjx.Model:
        """The model with this env's slot boxes; under vmap these fields become per-env (batched model)."""
        m = self.mjx_model
        if self.config.num_slots == 0:
            return m
        geo = slot_geometry(self.objects, ids, q)
        size = geo.box_size.reshape(-1, 3)
        return m.replace(
            geom_size=m.geom_size.at[self._slot_geoms].set(size),
            geom_pos=m.geom_pos.at[self._slot_geoms].set(geo.box_pos.reshape(-1, 3)),
            geom_rbound=m.geom_rbound.at[self._slot_geoms].set(jnp.linalg.norm(size, axis=-1)),
        )

    def _place_mocaps(self, d: mjx.Data, ids: jnp.ndarray, q: jnp.ndarray) -> mjx.Data:
        if self.config.num_slots == 0:
            return d
        geo = slot_geometry(self.objects, ids, q)
        return d.replace(
            mocap_pos=d.mocap_pos.at[self._slot_mocaps].set(geo.mocap_pos),
            mocap_quat=d.mocap_quat.at[self._slot_mocaps].set(geo.mocap_quat),
        )

    def _object_distances(self, d: mjx.Data) -> jnp.ndarray:
        """Signed distance of each of one physics step's contacts, +inf where it is not a humanoid-object pair.

        MJX reports a distance only for touching pairs (separated ones carry a large sentinel)."""
        c = _contact_of(d)
        return jnp.where(jnp.isin(c.geom, self._object_geoms).any(axis=-1), c.dist, jnp.inf)

    def _object_contact(self, d: mjx.Data) -> jnp.ndarray:
        """c for one physics step: any humanoid-object pair with signed distance below ``contact_distance`` (<= 0)."""
        if self.config.num_slots == 0:
            return jnp.array(False)
        return jnp.any(self._object_distances(d) < self.config.contact_distance)

    def _object_penetration(self, d: mjx.Data) -> jnp.ndarray:
        """The deepest humanoid-object contact's depth (metres, >= 0) in one physics step's contacts."""
        if self.config.num_slots == 0:
            return jnp.float32(0.0)
        return jnp.max(-self._object_distances(d), initial=0.0).astype(jnp.float32)

    def _make_data(self, qpos, qvel, ids, q, mask):
        m = self._env_model(ids, q)
        d = self._data0.replace(qpos=qpos, qvel=qvel, ctrl=qpos[7:])
        d = mjx.kinematics(m, self._place_mocaps(d, ids, q))
        return d, d.xpos[_BODY]

    def _advance(self, data, ids, q, target):
        m = self._env_model(ids, q)
        d = data.replace(ctrl=target)

        def substep(_, carry):
            d, touched = carry
            d = mjx.step(m, d)
            return d, touched | self._object_contact(d)

        d, touched = jax.lax.fori_loop(0, self.config.substeps, substep, (d, jnp.array(False)))
        penetration = self._object_penetration(d)  # the last substep's contacts (its start state), as native's sensors
        d = mjx.kinematics(m, d)  # xpos after mjx.step lags qpos by one physics step; refresh it
        return d, d.qpos, d.qvel, d.xpos[_BODY], touched, penetration
