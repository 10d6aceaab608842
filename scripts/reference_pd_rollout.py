"""How far the reference-PD controller (PD target = the reference's next pose) tracks a clip.

The warm start (inferact/rl/warm_start.py) fits the fresh policy to this controller, so how long it
lasts from a start frame says what the warm start can give and where PPO must take over:

    python scripts/reference_pd_rollout.py --motion proc:sit:0.45 --starts 0 2 4 6 8
    python scripts/reference_pd_rollout.py --motion ../shared/data/motions/lie_down.npy --starts 0 0.5 1 3 6 10

Each start is unperturbed (no initial noise), with the layout the tracker would give the clip.
"""

from __future__ import annotations

import argparse
import dataclasses


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", required=True, help="a clip file or proc:KIND:HEIGHT spec, as for track train")
    parser.add_argument("--starts", type=float, nargs="+", default=[0.0], help="start times in seconds")
    args = parser.parse_args(argv)

    import jax
    import numpy as np

    from inferact.rl.config import cpu_config
    from inferact.rl.tracker import TrackConfig, setup
    from inferact.rl.warm_start import reference_action

    st = setup(dataclasses.replace(TrackConfig(motions=(args.motion,)), ppo=cpu_config()))
    env, motion = st.env(), st.motions[0]
    step = jax.jit(lambda s: env.step(s, reference_action(env, s)))
    print(f"{motion.name}: {motion.num_frames} frames; layout {st.layouts[0]}")
    for t0 in args.starts:
        state = env.reset_to(jax.random.PRNGKey(0), 0, t0)
        rewards = []
        for _ in range(motion.num_frames):
            state = step(state)
            rewards.append(float(state.reward))
            if bool(state.done):
                break
        print(f"  start {t0:5.2f} s: {len(rewards):4d} steps before the episode ended, mean reward {np.mean(rewards):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
