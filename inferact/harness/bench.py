"""``inferact bench``: physics steps/s and end-to-end PPO samples/s vs number of envs.

The scene is the one every Table 1 method trains on: the humanoid tracking a sitting
clip with one catalogue chair in its slot. Physics is timed with small random actions
(the DESIGN.md protocol); PPO is timed over whole training iterations (rollout + GAE +
epochs x minibatches of updates), after compilation. Results go to
``results/bench/<card>.json`` with the command, commit, device and versions.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

from inferact.errors import InferactError


def _device_memory() -> dict:
    import jax

    try:
        stats = jax.devices()[0].memory_stats() or {}
    except Exception:  # noqa: BLE001 - CPU backends have no memory stats
        stats = {}
    return {k: int(stats[k]) for k in ("peak_bytes_in_use", "bytes_limit") if k in stats}


def bench_physics(env, num_envs: int, steps: int, seed: int = 0) -> dict:
    """Control steps of ``num_envs`` envs under small random actions; returns rates and compile time."""
    import jax
    import jax.numpy as jnp

    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))

    @jax.jit
    def run(state, key):
        def body(s, k):
            a = 0.1 * jax.random.normal(k, (num_envs, env.action_size))
            s = step(s, a)
            return s, s.metrics["nan_resets"].sum()

        s, nans = jax.lax.scan(body, state, jax.random.split(key, steps))
        return s, nans.sum()

    key = jax.random.PRNGKey(seed)
    t0 = time.perf_counter()
    state = reset(jax.random.split(key, num_envs))
    state, _ = run(state, key)
    jax.block_until_ready(state.obs)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    state, nans = run(state, jax.random.fold_in(key, 1))
    jax.block_until_ready(state.obs)
    wall = time.perf_counter() - t0
    control = num_envs * steps / wall
    return {
        "num_envs": num_envs,
        "control_steps_per_s": control,
        "physics_steps_per_s": control * env.config.substeps,
        "compile_s": compile_s,
        "nan_resets_per_1k_env_steps": 1000.0 * float(nans) / (num_envs * steps),
    }


def bench_ppo(env, ppo_config, iterations: int) -> dict:
    """Whole PPO iterations (rollout + updates); samples/s after the first (compiling) iteration."""
    import jax

    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.ppo import init_train_state, make_training_iteration

    nets = make_ppo_networks(ppo_config.network, env.observation_size, env.action_size, ppo_config.obs_clip)
    t0 = time.perf_counter()
    ts = init_train_state(env, nets, ppo_config)
    it = make_training_iteration(env, nets, ppo_config, None)
    ts, _, _ = it(ts)
    jax.block_until_ready(ts.step)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iterations):
        ts, metrics, _ = it(ts)
    jax.block_until_ready(ts.step)
    wall = time.perf_counter() - t0
    return {
        "num_envs": ppo_config.num_envs,
        "ppo_samples_per_s": iterations * ppo_config.batch_size / wall,
        "ppo_iteration_s": wall / iterations,
        "ppo_compile_s": compile_s,
        "batch_size": ppo_config.batch_size,
    }


def card_name() -> str:
    import jax

    d = jax.devices()[0]
    if d.platform == "cpu":
        return "cpu"
    kind = d.device_kind.lower()
    for name in ("h200", "h100", "a100", "l40s", "a10g", "rtx 4090"):
        if name in kind:
            return name.replace(" ", "")
    return kind.split()[-1]


def run_bench(args) -> int:
    import jax

    from inferact.harness.run_dir import device_string, git_state, package_versions
    from inferact.rl.tracker import TrackConfig, resolve_config, setup

    env_counts = [int(n) for n in args.envs.split(",")] if args.envs else None
    on_gpu = jax.devices()[0].platform != "cpu"
    if env_counts is None:
        env_counts = [1024, 4096, 8192, 16384] if on_gpu else [8, 32]
    if any(n < 1 for n in env_counts):
        raise InferactError(f"--envs must be positive integers, got {args.envs}")
    cfg = resolve_config(TrackConfig(motions=(args.motion,), preset="paper" if on_gpu else "smoke"))
    env_cfg = dataclasses.replace(cfg.env, solver_iterations=args.iterations, ls_iterations=args.ls_iterations)
    cfg = dataclasses.replace(cfg, env=env_cfg)
    st = setup(cfg)
    env = st.env()
    rows = []
    for n in env_counts:
        row = bench_physics(env, n, args.steps)
        if not args.no_ppo:
            ppo_cfg = dataclasses.replace(cfg.ppo, num_envs=n)
            row.update(bench_ppo(env, ppo_cfg, args.ppo_iterations))
        row.update(_device_memory())
        rows.append(row)
        print(json.dumps(row), flush=True)
    best = max(rows, key=lambda r: r["physics_steps_per_s"])
    record = {
        "command": " ".join(["inferact", *sys.argv[1:]]) if sys.argv else "inferact bench",
        "device": device_string(),
        "card": card_name(),
        "commit": git_state().get("commit"),
        "versions": package_versions(),
        "scene": {"motion": st.names[0], "layout": [s.object for s in st.layouts[0].slots],
                  "solver_iterations": env_cfg.solver_iterations, "ls_iterations": env_cfg.ls_iterations,
                  "substeps": env_cfg.substeps, "contact_pairs": int(env.mj_model.npair)},
        "num_envs": best["num_envs"],
        "physics_steps_per_s": best["physics_steps_per_s"],
        "ppo_samples_per_s": max((r.get("ppo_samples_per_s", 0.0) for r in rows), default=0.0),
        "compile_s": best["compile_s"],
        "rows": rows,
    }
    out = Path(args.out) if args.out else Path("results/bench") / f"{card_name()}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=2))
    print(f"best: {best['physics_steps_per_s'] / 1e3:.0f}k physics steps/s at {best['num_envs']} envs; "
          f"PPO {record['ppo_samples_per_s'] / 1e3:.0f}k samples/s -> {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("bench", help="physics and PPO throughput vs number of envs (writes results/bench/<card>.json)")
    p.add_argument("--motion", default="proc:sit:0.45", help="clip to track (its implied chair fills the slot)")
    p.add_argument("--envs", help="comma-separated env counts (default: 1024,4096,8192,16384 on GPU, 8,32 on CPU)")
    p.add_argument("--steps", type=int, default=100, help="timed control steps per env count")
    p.add_argument("--ppo-iterations", type=int, default=5, help="timed PPO iterations per env count")
    p.add_argument("--iterations", type=int, default=2, help="Newton solver iterations")
    p.add_argument("--ls-iterations", type=int, default=4, help="line-search iterations")
    p.add_argument("--no-ppo", action="store_true", help="physics only")
    p.add_argument("--out", help="output JSON (default results/bench/<card>.json)")
    p.set_defaults(func=run_bench)
