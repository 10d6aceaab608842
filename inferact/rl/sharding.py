"""Data-parallel PPO over every visible device: mesh, placements, per-env compute, shuffles.

Design (jitted iteration programs, GSPMD): the training iteration's two ``jax.jit``
programs (rollout, update; :mod:`inferact.rl.ppo`) run over a 1-D
:class:`~jax.sharding.Mesh` with axis ``"data"``. The env state, the
episode tracker and hence every rollout array are sharded on their leading env
axis (``NamedSharding(mesh, P("data"))``); parameters, optimiser state, normaliser
and RNG are replicated. With these placements XLA's SPMD partitioner turns every
mean over the global batch (losses, advantage standardisation, normaliser moments,
metrics) into a local partial sum plus an all-reduce, so the gradients ARE the
global-batch gradients, averaged across devices, and every device applies the same
Adam step to its replica. We chose this over ``shard_map`` + ``pmean`` for the whole
iteration because it keeps the hooks (``rollout_extras_fn``) and the metrics seeing
global arrays, and makes 1 and N devices the same program with the same result
structure. The one place we DO use ``shard_map`` is the vmapped env (``reset`` /
``step``, see :func:`per_env`): envs are independent, and under vmap a simulator's
``while_loop`` (MJX's solver) gets a batch-wide "any env still iterating" predicate,
which GSPMD would turn into a cross-device all-reduce every solver iteration;
inside ``shard_map`` each device loops over its own envs only.

Randomness is placement-independent: env reset keys are split per env and JAX's
partitionable threefry draws the same action noise for a given env whatever the
device count, so the first rollout on N devices equals the 1-device one. The
minibatch shuffle (:func:`shuffle_into_minibatches`) permutes WITHIN each device's
shard (each minibatch takes an equal slice from every device), so no rollout data
crosses devices; with one device it is exactly the global permutation. Hence
results after the first update differ between device counts only by which samples
share a minibatch, not in distribution.

Checkpoints hold gathered host arrays (``jax.device_get``), so a run saved on N
devices resumes on any count; :func:`place_train_state` re-shards a loaded state.
Single process only: across hosts (``jax.distributed``) the host-side gathers in
logging and checkpoints would need per-process shards.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from inferact.errors import require

DATA_AXIS = "data"
"""Name of the mesh axis the envs are split over."""

ENV_AXIS_FIELDS = ("env_state", "episode")
"""Train-state fields whose leaves all have the env batch as their leading axis."""


def resolve_devices(requested: int | None, num_envs: int, unroll_length: int = 1,
                    num_minibatches: int = 1) -> list[jax.Device]:
    """The first ``requested`` visible devices (all when None), checked against the batch.

    Raises :class:`InferactError` when more devices are asked for than are visible,
    when ``num_envs`` does not split evenly over them, or when a device's share of the
    rollout (``num_envs / n * unroll_length`` samples) does not split into
    ``num_minibatches`` equal parts (the per-device shuffle needs that).
    """
    available = jax.devices()
    n = len(available) if requested is None else int(requested)
    platform = available[0].platform
    require(1 <= n <= len(available),
            f"ppo devices={requested} but {len(available)} {platform} device(s) are visible; "
            f"set ppo.devices to at most {len(available)} (or leave it unset for all)")
    require(num_envs % n == 0,
            f"ppo num_envs={num_envs} does not split over {n} {platform} devices; make num_envs a multiple "
            f"of {n} or set ppo.devices to a divisor of it")
    local = num_envs // n * unroll_length
    require(local % num_minibatches == 0,
            f"ppo: each of the {n} devices holds {local} samples per rollout, not divisible by "
            f"num_minibatches={num_minibatches}; change num_envs, unroll_length or num_minibatches")
    return list(available[:n])


def make_mesh(devices: list[jax.Device]) -> Mesh:
    """A 1-D mesh with axis ``"data"`` over ``devices``."""
    return Mesh(list(devices), (DATA_AXIS,))


def mesh_for_config(config) -> Mesh:
    """The mesh a :class:`~inferact.rl.config.PPOConfig` asks for (``config.devices``)."""
    return make_mesh(resolve_devices(config.devices, config.num_envs, config.unroll_length,
                                     config.num_minibatches))


def env_sharding(mesh: Mesh) -> NamedSharding:
    """Split the leading (env) axis over the mesh."""
    return NamedSharding(mesh, P(DATA_AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
    """A full copy on every device of the mesh."""
    return NamedSharding(mesh, P())


def train_state_shardings(train_state: Any, mesh: Mesh) -> Any:
    """A pytree like ``train_state`` of shardings: env-axis fields split, the rest replicated."""
    rep, split = replicated(mesh), env_sharding(mesh)
    shardings = jax.tree_util.tree_map(lambda _: rep, train_state)
    return shardings.replace(**{name: jax.tree_util.tree_map(lambda _: split, getattr(train_state, name))
                                for name in ENV_AXIS_FIELDS})


def place_train_state(train_state: Any, mesh: Mesh) -> Any:
    """``train_state`` moved onto the mesh (a no-op for leaves already placed right)."""
    return jax.device_put(train_state, train_state_shardings(train_state, mesh))


def per_env(batched_fn: Callable, mesh: Mesh) -> Callable:
    """Run a function of env-batched arguments on each device's own envs.

    ``batched_fn`` (e.g. ``jax.vmap(env.step)``) takes and returns pytrees whose every
    leaf has the env batch as its leading axis, with no interaction between envs.
    """

    def run(*args):
        spec = P(DATA_AXIS)
        # check_vma off: every output is declared split, so there is no replication to verify,
        # and simulator internals need not carry varying-axis annotations.
        return jax.shard_map(batched_fn, mesh=mesh, in_specs=(spec,) * len(args), out_specs=spec,
                             check_vma=False)(*args)

    return run


def shuffle_into_minibatches(data: Any, key: jax.Array, num_minibatches: int, mesh: Mesh) -> Any:
    """Shuffle flat (N, ...) samples into (num_minibatches, N / num_minibatches, ...).

    The samples must be sharded contiguously over the mesh (device d holds rows
    [d*N/D, (d+1)*N/D), as the env-major rollout flattening gives). Each device
    permutes its own rows with its own key and every minibatch takes an equal slice
    of every device's rows, so the minibatch stays split over the mesh and nothing
    is communicated. With one device this is ``permutation(key, N)`` exactly.
    """
    d = mesh.shape[DATA_AXIS]
    n = jax.tree_util.tree_leaves(data)[0].shape[0]
    local = n // d
    keys = key[None] if d == 1 else jax.random.split(key, d)
    perms = jax.vmap(jax.random.permutation, (0, None))(keys, local)  # (D, local)
    split_rows = NamedSharding(mesh, P(DATA_AXIS))
    split_mb = NamedSharding(mesh, P(None, DATA_AXIS))

    def shuffle(x):
        x = jax.lax.with_sharding_constraint(x.reshape(d, local, *x.shape[1:]), split_rows)
        x = jax.vmap(lambda rows, perm: jnp.take(rows, perm, axis=0))(x, perms)
        x = x.reshape(d, num_minibatches, local // num_minibatches, *x.shape[2:])
        x = jnp.swapaxes(x, 0, 1).reshape(num_minibatches, n // num_minibatches, *x.shape[3:])
        return jax.lax.with_sharding_constraint(x, split_mb)

    return jax.tree_util.tree_map(shuffle, data)
