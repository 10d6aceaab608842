"""Choose the tracking env's physics backend from ``EnvConfig.backend`` (auto | native | mjx)."""

from __future__ import annotations

from inferact.sim.config import EnvConfig


def make_tracking_env(motions, objects=(), layout=None, config: EnvConfig = EnvConfig()):
    """The tracking env on the configured backend ('auto': MJX where JAX sees a GPU, else native MuJoCo)."""
    config = config.resolved()
    if config.backend == "native":
        from inferact.sim.native_env import NativeTrackingEnv

        return NativeTrackingEnv(motions, objects, layout, config)
    from inferact.sim.env import TrackingEnv

    return TrackingEnv(motions, objects, layout, config)
