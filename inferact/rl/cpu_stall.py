"""A warning for a known XLA:CPU stall: PPO over many MJX envs on a small CPU.

On the 2-core CI machine a PPO iteration of the MJX tracking env with 32 envs never
finishes (all threads idle in ``block_until_ready``; 4 and 8 envs run), with and without
``--xla_cpu_multi_thread_eigen=false``. The cause is not known, so this only warns.
"""

from __future__ import annotations

import sys

CPU_SAFE_ENVS = 8
"""The most envs seen to run PPO over the MJX env on XLA:CPU (2 cores)."""


def warn_if_cpu_stall_risk(num_envs: int, physics: str = "mjx", platform: str | None = None) -> str | None:
    """Print (to stderr) and return a one-line warning when ``num_envs`` MJX envs exceed CPU_SAFE_ENVS on
    XLA:CPU (``physics`` is the env backend: the native backend runs its physics outside XLA)."""
    if physics != "mjx":
        return None
    if platform is None:
        import jax

        platform = jax.default_backend()
    if platform != "cpu" or num_envs <= CPU_SAFE_ENVS:
        return None
    msg = (f"warning: {num_envs} envs on XLA:CPU: PPO over the MJX env has stalled forever at 32 envs on a 2-core "
           f"CPU ({CPU_SAFE_ENVS} run); if it hangs, use --set ppo.num_envs={CPU_SAFE_ENVS} or a GPU, or the native backend (--set env.backend=native)")
    print(msg, file=sys.stderr, flush=True)
    return msg
