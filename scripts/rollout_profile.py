#!/usr/bin/env python3
"""Where along its clip a trained controller loses reward: step-by-step terms of its rollouts.

Prints, for the last checkpoint of a run folder (tracker, layout run on its most probable layouts, SUMMON in physics):

* the deterministic rollout from frame 0 without start noise (``inferact.viz.trajectory``): per
  printed step the simulated and reference pelvis height, the largest key-body error, the reward and
  each reward term, and the largest hinge error with its DoF index;
* with ``--perturbed N``: the first N of the evaluation's perturbed rollouts (``track eval``'s seeds
  and noise), each with the step at which it ended early, if it did, and its largest error;
* with ``--bodies FROM``: from step FROM of that rollout on, every EVERY-th step, the simulated and reference
  pelvis position (x, y, z) and the three key bodies (the success bound's hands, feet, head, pelvis) furthest from
  the reference: which body, and in which direction, ends a rollout at the 0.3 m bound;
* with ``--starts SECONDS...``: rollouts started at those clip times without start noise (as a
  reference-state start in training), each with the clip frame it reached: whether the controller
  can go on from a phase when started inside it, or only never learned to reach it.

    python scripts/rollout_profile.py runs/cpu/sit_h0.45_term03 --every 10
    python scripts/rollout_profile.py runs/cpu/lie_down --steps 8 --every 1 --perturbed 16
    python scripts/rollout_profile.py runs/cpu/lie_down --steps 0 --starts 14 15 16 17
    python scripts/rollout_profile.py runs/cpu/chair_mo --steps 0 --bodies 470 --every 4
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def profile(trajectories, steps: int | None, every: int) -> None:
    for t in trajectories:
        n = len(t.terms["reward"]) if steps is None else min(steps, len(t.terms["reward"]))
        rows = slice(0, n, every)
        hinge = np.abs(t.qpos[:, 7:] - t.ref_qpos[:, 7:])
        print(f"{t.motion}: {len(t.terms['reward'])} steps alive, mean reward {t.terms['reward'].mean():.3f}, "
              f"largest error {t.terms['max_body_error'].max():.3f} m at step {int(t.terms['max_body_error'].argmax())}")
        print("  step          ", np.arange(n)[rows])
        print("  pelvis z sim  ", t.qpos[:n, 2][rows])
        print("  pelvis z ref  ", t.ref_qpos[:n, 2][rows])
        for key in ("max_body_error", "reward", *sorted(k for k in t.terms if k.startswith("r_"))):
            print(f"  {key:<14}", t.terms[key][:n][rows])
        print("  hinge err max ", hinge[:n].max(1)[rows])
        print("  hinge err dof ", hinge[:n].argmax(1)[rows])


def key_bodies(trajectories, first: int, every: int) -> None:
    from inferact.character import skeleton as sk
    from inferact.character.kinematics import forward_kinematics

    ids = [int(i) for i in sk.METRIC_BODY_IDS]
    for t in trajectories:
        n = len(t.terms["reward"])
        sim, _ = forward_kinematics(t.qpos[:n])
        ref, _ = forward_kinematics(t.ref_qpos[:n])
        error = np.linalg.norm(sim[:, ids] - ref[:, ids], axis=-1)
        print(f"{t.motion}: key bodies from step {first} ({n} steps alive); pelvis (x, y, z) in metres")
        if first >= n:
            print(f"  the rollout ended before step {first}")
            continue
        for s in [*range(first, n, every), *([n - 1] if (n - 1 - first) % every else [])]:
            worst = np.argsort(-error[s])[:3]
            print(f"  step {s:4d}  pelvis sim {np.round(sim[s, 0], 2)}  ref {np.round(ref[s, 0], 2)}  "
                  + "  ".join(f"{sk.BODY_NAMES[ids[int(i)]]} {error[s, int(i)]:.2f}" for i in worst))


def _controller_env(run: Path, evaluation: bool):
    """(policy networks, params, motion names, env): the evaluation's env, or its unperturbed twin.

    Any trained run folder: a tracker run, a layout run (on its most probable layouts) or SUMMON in physics."""
    from inferact.eval.tracking import EvalConfig
    from inferact.viz.trajectory import load_controller

    env, networks, params, names, _, _ = load_controller(run, EvalConfig() if evaluation else None)
    return networks, params, names, env


def _rollout(env, networks, params, length: int):
    """``one(key, clip, t0)``: ``length`` policy steps from clip time ``t0`` -> (max body error, terminated, done) per step."""
    import jax

    def one(key, clip, t0):
        def body(state, _):
            nxt = env.step(state, networks.policy_mean(params, state.obs))
            return nxt, (nxt.metrics["max_body_error"], nxt.metrics["terminated"], nxt.done)

        return jax.lax.scan(body, env.reset_to(key, clip, t0), None, length=length)[1]

    return one


def perturbed(run: Path, count: int) -> None:
    import jax
    import jax.numpy as jnp

    from inferact.eval.tracking import EvalConfig, clip_steps

    networks, params, names, env = _controller_env(run, evaluation=True)
    evaluation = EvalConfig()
    keys = jax.random.split(jax.random.PRNGKey(evaluation.seed), evaluation.num_rollouts)[:count]
    for clip, (name, length) in enumerate(zip(names, clip_steps(env))):
        one = _rollout(env, networks, params, length)
        err, terminated, done = jax.device_get(jax.jit(jax.vmap(lambda k: one(k, jnp.int32(clip), 0.0)))(keys))
        print(f"{name}: {count} perturbed rollouts of {length} steps")
        for i in range(count):
            end = int(np.argmax(done[i])) if done[i].any() else length - 1
            early = bool(terminated[i][: end + 1].any())
            print(f"  rollout {i:2d}: {'ended early at step ' + str(end) if early else 'ran to the end':<26} "
                  f"largest error {err[i][: end + 1].max():.3f} m")


def from_starts(run: Path, starts: list[float]) -> None:
    import jax
    import jax.numpy as jnp

    from inferact.errors import InferactError
    from inferact.eval.tracking import clip_steps

    networks, params, names, env = _controller_env(run, evaluation=False)
    fps = 1.0 / env.dt

    for clip, (name, length) in enumerate(zip(names, clip_steps(env))):
        if max(starts) * fps >= length:
            raise InferactError(f"--starts {max(starts)} s is past the end of {name} ({length / fps:.2f} s); give earlier clip times")
        one = _rollout(env, networks, params, length)
        err, terminated, done = jax.device_get(jax.jit(jax.vmap(lambda t: one(jax.random.PRNGKey(0), jnp.int32(clip), t)))(
            jnp.asarray(starts, jnp.float32)))
        print(f"{name}: rollouts from clip times {starts} s ({length} frames)")
        for i, t0 in enumerate(starts):
            first = int(round(t0 * fps))
            alive = int(np.argmax(done[i])) if done[i].any() else length
            reached = min(first + alive, length - 1)
            how = "ended early" if terminated[i][:alive + 1].any() else "ran to the clip's end"
            print(f"  from {t0:6.2f} s (frame {first:4d}): {how} at frame {reached:4d} after {alive:4d} steps, "
                  f"largest error {err[i][: alive + 1].max():.3f} m")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run folder with a checkpoint (tracker, layout or SUMMON in physics)")
    parser.add_argument("--steps", type=int, default=None, help="print only the first STEPS steps (default: all)")
    parser.add_argument("--every", type=int, default=10, help="print every EVERY-th step (default 10)")
    parser.add_argument("--perturbed", type=int, default=0, metavar="N",
                        help="also run the first N of the evaluation's perturbed rollouts (at most 16)")
    parser.add_argument("--starts", type=float, nargs="+", default=[], metavar="SECONDS",
                        help="also run unperturbed rollouts from these clip times (seconds)")
    parser.add_argument("--bodies", type=int, default=None, metavar="FROM",
                        help="also print the pelvis position and the three furthest key bodies from step FROM on")
    args = parser.parse_args(argv)
    if args.every < 1 or (args.steps is not None and args.steps < 0) or not 0 <= args.perturbed <= 16:
        parser.error("--every must be >= 1, --steps >= 0 (0: no step table), --perturbed within 0..16")
    if args.bodies is not None and args.bodies < 0:
        parser.error("--bodies is a step of the rollout, >= 0")
    if any(t < 0 for t in args.starts):
        parser.error("--starts are clip times in seconds, >= 0")
    np.set_printoptions(precision=3, suppress=True, linewidth=200)
    from inferact.errors import InferactError

    try:
        if args.steps != 0 or args.bodies is not None:
            from inferact.viz.trajectory import run_trajectories

            trajectories = run_trajectories(args.run)  # one deterministic rollout for the step table and --bodies
            if args.steps != 0:
                profile(trajectories, args.steps, args.every)
            if args.bodies is not None:
                key_bodies(trajectories, args.bodies, args.every)
        if args.perturbed:
            perturbed(args.run, args.perturbed)
        if args.starts:
            from_starts(args.run, args.starts)
    except InferactError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
