#!/usr/bin/env bash
# One device call of at most DEADLINE_S seconds: optionally the benchmark, then train (or continue)
# the tracker (paper preset) on the given clips with the objects they imply, then evaluate it.
# Usage on the GPU machine, from a folder holding the repo, .whl/ and the clips:
#   [BENCH_ENVS=4096,8192,16384] [DEADLINE_S=570] bash scripts/gpu_track.sh RUN_DIR MOTION...
# Results land in $OUT as each part finishes, so a cut-off call still returns them: run.log (all
# output), bench.json, metrics.jsonl (copied every 30 s), track_run.tgz (the run folder), eval.json,
# jax_cache.tgz. Put track_run.tgz / jax_cache.tgz from the last call into .carry/ to resume with a
# warm compile cache. Other knobs: TRACK_SET (extra --set overrides), EVAL_ROLLOUTS (16),
# BENCH_STEPS (50), BENCH_PPO_ITERS (3), EVAL_RESERVE_S (seconds kept for eval + tarballs, 150).
set -uo pipefail
T0=$SECONDS
DEADLINE_S=${DEADLINE_S:-570}
EVAL_RESERVE_S=${EVAL_RESERVE_S:-150}
RUN=$1; shift
LOG=$OUT/run.log
source scripts/gpu_env.sh || exit 1
left() { echo $(( DEADLINE_S - (SECONDS - T0) )); }
say() { echo "[gpu_track +$(( SECONDS - T0 ))s] $*" | tee -a "$LOG"; }

{ nvidia-smi -L; python3 -c "import jax, flax, optax, mujoco, numpy; from mujoco import mjx
print('jax', jax.__version__, 'flax', flax.__version__, 'optax', optax.__version__, 'mujoco', mujoco.__version__, 'numpy', numpy.__version__)
print(jax.devices())"; } 2>&1 | tee -a "$LOG"
if [ -f .carry/jax_cache.tgz ]; then mkdir -p "$JAX_COMPILATION_CACHE_DIR" && tar xzf .carry/jax_cache.tgz -C "$JAX_COMPILATION_CACHE_DIR"; fi
if [ -f .carry/track_run.tgz ]; then tar xzf .carry/track_run.tgz && say "resuming $RUN"; fi

if [ -n "${BENCH_ENVS:-}" ]; then
  say "bench at $BENCH_ENVS envs"
  timeout $(( $(left) - EVAL_RESERVE_S - 120 )) python3 -m inferact bench --envs "$BENCH_ENVS" --steps "${BENCH_STEPS:-50}" \
    --ppo-iterations "${BENCH_PPO_ITERS:-3}" --out "$OUT/bench.json" 2>&1 | grep -v -i warp | tee -a "$LOG"
fi

# --minutes counts from the start of PPO (compile included); setup before it and the final
# in-training evaluation after it take about a minute more, hence the 1-minute margin.
TRAIN_S=$(( $(left) - EVAL_RESERVE_S ))
MINUTES=$(python3 -c "print(round(max(0.5, $TRAIN_S / 60 - 1.0), 2))")
say "train $RUN for $MINUTES min"
( while sleep 30; do cp "$RUN/metrics.jsonl" "$OUT/" 2>/dev/null; done ) &
COPIER=$!
timeout "$TRAIN_S" python3 -m inferact track train --motion "$@" --layout auto --preset paper --seed 0 --out "$RUN" \
  --minutes "$MINUTES" --quiet --set env.solver_iterations=2 env.ls_iterations=4 eval_interval=40 \
  ppo.checkpoint_env_state=false ppo.keep_checkpoints=1 ${TRACK_SET:-} 2>&1 | grep -v -i warp | tee -a "$LOG"
kill "$COPIER" 2>/dev/null
cp "$RUN/metrics.jsonl" "$OUT/" 2>/dev/null
tar czf "$OUT/track_run.tgz" "$RUN" && say "run folder: $(du -h "$OUT/track_run.tgz" | cut -f1)"

say "evaluate $RUN"
timeout $(( $(left) - 20 )) python3 -m inferact track eval "$RUN" --rollouts "${EVAL_ROLLOUTS:-16}" --json \
  > "$OUT/eval.json" 2> >(grep -v -i warp | tee -a "$LOG")
cat "$OUT/eval.json" | python3 -c "import json, sys; d = json.load(sys.stdin); print('eval: tracking', d['tracking_score'], 'success', d['success_rate'])" 2>&1 | tee -a "$LOG"

if [ -d "$JAX_COMPILATION_CACHE_DIR" ]; then
  tar czf "$OUT/jax_cache.tgz" -C "$JAX_COMPILATION_CACHE_DIR" . && say "compile cache: $(du -h "$OUT/jax_cache.tgz" | cut -f1)"
fi
say "done"
ls -la "$OUT" | tee -a "$LOG"
