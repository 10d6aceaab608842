"""Batched, threaded physics on MuJoCo's C library: the native backend's half of the tracking env.

Host-side numpy only (no JAX): :class:`NativePhysics` advances N envs by one control step
through ``mujoco.rollout`` (MuJoCo's own thread pool over ``mj_step``) and reads back what
the shared observation/reward functions need. The env calls it through
``jax.pure_callback`` (see :mod:`inferact.sim.native_env`), so it must be a pure function
of its inputs: the whole physics state (time, qpos, qvel) travels in, and every env's
solver warm start begins at zero each control step (it stays warm across the substeps).

What comes from MuJoCo itself:
* body positions: ``mj_kinematics`` of the final state. The model's ``framepos`` sensors
  are read after each ``mj_step``, i.e. at the state *before* integration (one substep
  stale, as ``xpos`` after ``mjx.step``), so they serve the stale-free check in the tests,
  not the observation.
* the contact flag c_t (and the penetration depth of ``env.max_penetration``): one ``contact`` sensor per slot (humanoid subtree vs the slot's
  body: the count of MuJoCo's own contacts between them and the smallest distance), so a
  slot counts when it has a contact deeper than ``contact_distance`` (<= 0: touching), the
  same test as MJX's over the same pairs. Like MJX's ``d.contact`` after ``mjx.step``, a
  substep's sensor describes the state that substep started from. (Distance sensors per
  humanoid geom would measure the same and cost a quarter of the physics step.)

Per-env layouts: MuJoCo's rollout takes one MjModel per env (same sizes), so each distinct
tuple of slot object ids gets its own model copy with those boxes (cached); the placement
(x, y, yaw) is mocap state, passed per env as part of the control vector. One cached model
per object combination is cheaper than one model per env: envs share them, and a layout
change is a dictionary lookup, not a copy.
"""

from __future__ import annotations

import copy
from collections import OrderedDict

import mujoco
import numpy as np
from mujoco import rollout

from inferact.character import skeleton as sk
from inferact.sim.slots import PARK_DEPTH, TINY_HALF_SIZE, ObjectTable
from inferact.sim.world import World

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
_BODIES = slice(1, 1 + sk.NUM_BODIES)  # MuJoCo body 0 is the world
MAX_CACHED_MODELS = 512


def sensor_xml(num_slots: int) -> str:
    """framepos of every humanoid body, then per slot a contact sensor: [number of contacts, smallest distance]."""
    rows = [f'<framepos name="pos_{b}" objtype="xbody" objname="{b}"/>' for b in sk.BODY_NAMES]
    rows += [f'<contact name="contact_slot{s}" subtree1="{sk.BODY_NAMES[0]}" body2="slot{s}" num="1" '
             f'data="found dist" reduce="mindist"/>' for s in range(num_slots)]
    return "<sensor>" + "".join(rows) + "</sensor>"


def native_model(world: World) -> mujoco.MjModel:
    """The world's model plus the sensors above; physics options exactly as the MJX model's."""
    sensors = sensor_xml(world.num_slots)
    model = mujoco.MjModel.from_xml_string(world.xml.replace("</mujoco>", sensors + "</mujoco>"))
    # A blow-up must reach the env as NaN (reset there and counted in metrics['nan_resets'], as
    # on MJX), not be papered over by MuJoCo's silent reset to the model's default pose.
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return model


class NativePhysics:
    """N envs of the world on MuJoCo's C library; ``step`` and ``kinematics`` are pure in their inputs."""

    def __init__(self, world: World, objects: ObjectTable, substeps: int, contact_distance: float, threads: int):
        self.world = world
        self.substeps = int(substeps)
        self.threads = int(threads)
        self.model = native_model(world)
        self._centers = np.asarray(objects.centers, np.float64)
        self._half = np.asarray(objects.half_sizes, np.float64)
        self._slot_geoms = world.slot_geom_ids  # (L, B)
        self._models: OrderedDict[tuple[int, ...], mujoco.MjModel] = OrderedDict()
        self._datas = [mujoco.MjData(self.model) for _ in range(self.threads)]
        self._kin_data = mujoco.MjData(self.model)
        self._warm: np.ndarray | None = None
        # nthread=0 runs on the calling thread; a pool needs one MjData per thread
        self._runner = rollout.Rollout(nthread=self.threads if self.threads > 1 else 0)
        self.nstate = mujoco.mj_stateSize(self.model, _STATE)
        self.ncontrol = mujoco.mj_stateSize(self.model, _CONTROL)
        self._nq, self._nv, self._nu = self.model.nq, self.model.nv, self.model.nu
        self.contact_distance = float(contact_distance)
        first = 3 * sk.NUM_BODIES  # after the framepos sensors: per slot (found, dist)
        self._found_cols = np.arange(first, self.model.nsensordata, 2)
        self._dist_cols = self._found_cols + 1

    # ---- layouts ---------------------------------------------------------------------------
    def model_for(self, ids: tuple[int, ...]) -> mujoco.MjModel:
        """The model whose slot boxes are objects ``ids`` (-1: empty slot, boxes parked below the floor)."""
        model = self._models.get(ids)
        if model is not None:
            self._models.move_to_end(ids)
            return model
        model = copy.copy(self.model)
        for slot, obj in enumerate(ids):
            geoms = self._slot_geoms[slot]
            if obj < 0:
                pos, half = np.array([0.0, 0.0, PARK_DEPTH]), np.full(3, TINY_HALF_SIZE)
                model.geom_pos[geoms], model.geom_size[geoms] = pos, half
            else:
                model.geom_pos[geoms], model.geom_size[geoms] = self._centers[obj], self._half[obj]
            model.geom_rbound[geoms] = np.linalg.norm(model.geom_size[geoms], axis=-1)
            model.geom_aabb[geoms] = np.concatenate([np.zeros_like(model.geom_size[geoms]), model.geom_size[geoms]], axis=-1)
        self._models[ids] = model
        if len(self._models) > MAX_CACHED_MODELS:
            self._models.popitem(last=False)
        return model

    # ---- physics -----------------------------------------------------------------------------
    def step(self, qpos, qvel, ctrl, mocap_pos, mocap_quat, ids):
        """One control step for N envs: (N, nq), (N, nv), (N, nu), (N, L, 3), (N, L, 4), (N, L) ->
        next qpos (N, nq), qvel (N, nv), body positions (N, 15, 3), contact flag (N,) over the substeps and
        penetration (N,): the deepest humanoid-object contact's depth (metres, >= 0) in the last substep's contacts
        (the state that substep started from, as MJX's ``d.contact`` after its last ``mjx.step``)."""
        n = qpos.shape[0]
        models = [self.model_for(tuple(row)) for row in np.asarray(ids).reshape(n, -1).tolist()]
        state0 = np.empty((n, self.nstate))
        state0[:, 0] = 0.0  # time: nothing in the world depends on it
        state0[:, 1:1 + self._nq] = qpos
        state0[:, 1 + self._nq:1 + self._nq + self._nv] = qvel
        control = np.concatenate(
            [ctrl, np.asarray(mocap_pos).reshape(n, -1), np.asarray(mocap_quat).reshape(n, -1)], axis=-1)
        control = np.broadcast_to(control[:, None, :], (n, self.substeps, self.ncontrol))
        state, sensors = self._runner.rollout(models, self._datas, state0, control, control_spec=_CONTROL, nstep=self.substeps,
                             initial_warmstart=self._zero_warmstart(n))
        final = state[:, -1]
        qpos1 = final[:, 1:1 + self._nq]
        qvel1 = final[:, 1 + self._nq:1 + self._nq + self._nv]
        hit = (sensors[:, :, self._found_cols] > 0) & (sensors[:, :, self._dist_cols] < self.contact_distance)
        touched = hit.any(axis=(1, 2))
        last = sensors[:, -1]
        depth = np.where(last[:, self._found_cols] > 0, -last[:, self._dist_cols], 0.0)
        penetration = depth.max(axis=1, initial=0.0)
        return qpos1, qvel1, self.kinematics(qpos1), touched, penetration

    def _zero_warmstart(self, n: int) -> np.ndarray:
        """(n, nv) zeros, allocated once per batch size: every control step starts the solver cold, as MJX does."""
        if self._warm is None or self._warm.shape[0] != n:
            self._warm = np.zeros((n, self._nv))
        return self._warm

    def kinematics(self, qpos, mask=None):
        """Body positions (N, 15, 3) by ``mj_kinematics``; with ``mask`` only those envs (the rest zero)."""
        n = qpos.shape[0]
        out = np.zeros((n, sk.NUM_BODIES, 3))
        d, m = self._kin_data, self.model
        rows = range(n) if mask is None else np.flatnonzero(mask)
        for i in rows:
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            out[i] = d.xpos[_BODIES]
        return out

    def close(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None
