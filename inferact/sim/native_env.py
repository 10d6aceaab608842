"""The tracking env on native MuJoCo (the C library, threaded): the CPU backend.

Same class contract and the same JAX functions as the MJX env (everything in
:class:`inferact.sim.env.TrackingEnvBase`); only the physics differs. The physics step runs
on the host through ``jax.pure_callback`` inside the jitted, vmapped step, so the PPO
iteration stays jitted (the rollout program; GAE and the update are a second program, which
alone can enter JAX's persistent compile cache), checkpoints hold the same
kind of state, and hooks, evaluation and the progress bar need no second trainer. Under
``vmap`` the callback is called once for the whole batch (``vmap_method="broadcast_all"``),
which is where the threading happens (:class:`inferact.sim.native_physics.NativePhysics`).

The env's simulator state is :class:`NativeData` (qpos, qvel): all the physics state there
is, so a step is a pure function of its inputs and a run resumes bit-for-bit from a
checkpoint.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from inferact.character import skeleton as sk
from inferact.runs.interrupts import host_callback
from inferact.sim.config import EnvConfig
from inferact.runs.run_dir import available_threads
from inferact.sim.env import TrackingEnvBase
from inferact.sim.native_physics import NativePhysics
from inferact.sim.slots import slot_geometry


@struct.dataclass
class NativeData:
    """One env's physics state for the native backend."""

    qpos: jax.Array
    qvel: jax.Array


def _flat(x: np.ndarray, tail: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """(n, *per_env) view of a callback argument with any leading batch dims (none without vmap)."""
    lead = x.shape[: x.ndim - tail]
    return np.asarray(x).reshape((-1,) + x.shape[x.ndim - tail:]), lead


class NativeTrackingEnv(TrackingEnvBase):
    """The tracking env with its physics on MuJoCo's C library (``env.backend = native``)."""

    backend = "native"

    def __init__(self, motions, objects=(), layout=None, config: EnvConfig = EnvConfig()):
        super().__init__(motions, objects, layout, config)
        self.threads = config.threads or available_threads()
        self.physics = NativePhysics(self.world, self.objects, config.substeps, config.contact_distance, self.threads)
        self.mj_model = self.physics.model

    def set_threads(self, threads: int) -> None:
        """Use ``threads`` physics threads from now on (host side only: compiled programs stay valid)."""
        old = self.physics
        self.physics = NativePhysics(self.world, self.objects, self.config.substeps, self.config.contact_distance, int(threads))
        self.threads = int(threads)
        old.close()

    # ---- host callbacks (numpy in, numpy out; pure in their inputs) ------------------------------
    # A Ctrl-C during one reaches XLA as a runtime error; host_callback marks it as the interrupt it is.
    @host_callback
    def _host_step(self, qpos, qvel, target, mocap_pos, mocap_quat, ids):
        q, lead = _flat(qpos, 1)
        n, L = q.shape[0], self.config.num_slots
        qpos1, qvel1, body, touched, penetration = self.physics.step(
            q.astype(np.float64), np.asarray(qvel, np.float64).reshape(n, -1), np.asarray(target, np.float64).reshape(n, -1),
            np.asarray(mocap_pos, np.float64).reshape(n, L, 3), np.asarray(mocap_quat, np.float64).reshape(n, L, 4),
            np.asarray(ids).reshape(n, L))
        return (qpos1.astype(np.float32).reshape(lead + qpos1.shape[1:]),
                qvel1.astype(np.float32).reshape(lead + qvel1.shape[1:]),
                body.astype(np.float32).reshape(lead + body.shape[1:]),
                touched.reshape(lead),
                penetration.astype(np.float32).reshape(lead))

    @host_callback
    def _host_kinematics(self, qpos, mask):
        q, lead = _flat(qpos, 1)
        body = self.physics.kinematics(q.astype(np.float64), np.asarray(mask).reshape(-1))
        return body.astype(np.float32).reshape(lead + body.shape[1:])

    # ---- backend hooks ---------------------------------------------------------------------------
    def _make_data(self, qpos, qvel, ids, q, mask):
        mask = jnp.bool_(True) if mask is None else jnp.asarray(mask, bool)
        shape = jax.ShapeDtypeStruct((sk.NUM_BODIES, 3), jnp.float32)
        body_pos = jax.pure_callback(self._host_kinematics, shape, qpos, mask, vmap_method="broadcast_all")
        return NativeData(qpos=qpos, qvel=qvel), body_pos

    def _advance(self, data: NativeData, ids, q, target):
        L = self.config.num_slots
        if L:
            geo = slot_geometry(self.objects, ids, q)
            mocap_pos, mocap_quat = geo.mocap_pos, geo.mocap_quat
        else:  # the callback still wants (L, 3) / (L, 4) arrays
            mocap_pos, mocap_quat = jnp.zeros((0, 3), jnp.float32), jnp.zeros((0, 4), jnp.float32)
        shapes = (
            jax.ShapeDtypeStruct(data.qpos.shape, jnp.float32),
            jax.ShapeDtypeStruct(data.qvel.shape, jnp.float32),
            jax.ShapeDtypeStruct((sk.NUM_BODIES, 3), jnp.float32),
            jax.ShapeDtypeStruct((), jnp.bool_),
            jax.ShapeDtypeStruct((), jnp.float32),
        )
        qpos, qvel, body_pos, touched, penetration = jax.pure_callback(
            self._host_step, shapes, data.qpos, data.qvel, target, mocap_pos, mocap_quat, jnp.asarray(ids, jnp.int32),
            vmap_method="broadcast_all")
        return NativeData(qpos=qpos, qvel=qvel), qpos, qvel, body_pos, touched, penetration
