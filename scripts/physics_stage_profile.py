#!/usr/bin/env python3
"""Where a native physics step's time goes: microseconds per ``mj_step`` and per pipeline stage, on one thread.

The scene is the bench's (``inferact bench``: the humanoid tracking a sitting clip, one catalogue chair
in its slot), the states are reset states of the tracking env (reference-state starts along the
clip) held by PD targets at their own pose. Each state is stepped ``--steps`` times with ``mj_step``,
then each stage of the forward pass (``mj_kinematics`` ... ``mj_fwdConstraint``) is timed alone on
that state, so the stage column shows which part of MuJoCo a faster env step would have to shrink:

    python scripts/physics_stage_profile.py --envs 64 --steps 20

Run it on an otherwise idle machine: the figures are wall-clock microseconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

STAGES = ("kinematics", "comPos", "camlight", "tendon", "crb", "factorM", "collision", "makeConstraint", "transmission",
          "projectConstraint", "sensorPos", "fwdVelocity", "sensorVel", "fwdActuation", "fwdAcceleration", "fwdConstraint",
          "sensorAcc")
"""``mujoco.mj_<stage>`` in the order ``mj_forward`` runs them (integration, the rest of ``mj_step``, is small)."""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", default="proc:sit:0.45", help="clip of the scene (default: the bench's proc:sit:0.45)")
    parser.add_argument("--envs", type=int, default=64, help="reset states to profile (default 64)")
    parser.add_argument("--steps", type=int, default=20, help="mj_step calls, and timed calls of each stage, per state (default 20)")
    args = parser.parse_args(argv)
    if args.envs < 1 or args.steps < 1:
        parser.error("--envs and --steps must be >= 1")

    import mujoco
    import numpy as np

    from inferact.harness.bench import native_reset_states
    from inferact.rl.tracker import TrackConfig, resolve_config, setup
    from inferact.sim.config import EnvConfig

    cfg = resolve_config(TrackConfig(motions=(args.motion,), preset="cpu", env=EnvConfig(backend="native", threads=1)))
    env = setup(cfg).env()
    qpos, _, mocap_pos, mocap_quat, ids = native_reset_states(env, args.envs)
    ids = ids.reshape(args.envs, -1)
    stages = {name: getattr(mujoco, f"mj_{name}") for name in STAGES}
    spent = dict.fromkeys(STAGES, 0.0)
    step_s, ncon, nefc = 0.0, [], []
    for i in range(args.envs):
        model = env.physics.model_for(tuple(ids[i].tolist()))
        data = mujoco.MjData(model)
        data.qpos[:], data.ctrl[:] = qpos[i], qpos[i, 7:]
        data.mocap_pos[:], data.mocap_quat[:] = mocap_pos[i], mocap_quat[i]
        t0 = time.perf_counter()
        for _ in range(args.steps):
            mujoco.mj_step(model, data)
        step_s += time.perf_counter() - t0
        for _ in range(args.steps):
            for name, stage in stages.items():
                t0 = time.perf_counter()
                stage(model, data)
                spent[name] += time.perf_counter() - t0
        ncon.append(data.ncon)
        nefc.append(data.nefc)
    calls = args.envs * args.steps
    model = env.physics.model
    print(f"{args.motion}: {args.envs} reset states x {args.steps} steps, one thread; {model.npair} contact pairs, "
          f"{np.mean(ncon):.1f} contacts and {np.mean(nefc):.1f} constraint rows on average; solver "
          f"{mujoco.mjtSolver(model.opt.solver).name}, {model.opt.iterations} iterations")
    print(f"  mj_step            {1e6 * step_s / calls:6.1f} us  ({calls / step_s:,.0f} physics steps/s on one thread)")
    total = sum(spent.values())
    for name in STAGES:
        print(f"  {name:<18} {1e6 * spent[name] / calls:6.2f} us  {spent[name] / total:6.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
