#!/usr/bin/env bash
# One device call of at most DEADLINE_S seconds: optionally the benchmark, then train (or continue)
# the tracker (paper preset) on the given clips with the objects they imply, evaluating it at the
# given marks of total training time.
# Usage on the GPU machine, from a folder holding the repo, .whl/ and the clips:
#   [BENCH_ENVS=4096,8192,16384] [MARKS="8 end"] [DEADLINE_S=565] bash scripts/gpu_track.sh RUN_DIR MOTION...
# MARKS: total training minutes at which to stop, run `inferact track eval` and go on; "end" trains
# as long as the deadline allows (then evaluates); a trailing "noeval" skips the last evaluation.
# Results land in $OUT as each part finishes, so a cut-off call still returns them: run.log (all
# output), bench.json, metrics.jsonl (copied every 30 s), track_run.tgz (the run folder, refreshed
# after each training stage), eval_<minutes>min.json, jax_cache.tgz. On a fresh machine the run
# folder and the compile cache come from .carry/track_run.tgz and .carry/jax_cache.tgz (the last
# call's $OUT files); a machine still warm from the last call keeps its own, newer ones.
# Other knobs: TRACK_SET (extra --set overrides), EVAL_ROLLOUTS (16), BENCH_STEPS (50),
# BENCH_PPO_ITERS (3), BENCH_MAX_S (330), EVAL_RESERVE_S (seconds kept per evaluation, 100).
set -uo pipefail
T0=$SECONDS
DEADLINE_S=${DEADLINE_S:-565}
EVAL_RESERVE_S=${EVAL_RESERVE_S:-100}
RUN=$1; shift
LOG=$OUT/run.log
source scripts/gpu_env.sh || exit 1
left() { echo $(( DEADLINE_S - (SECONDS - T0) )); }
say() { echo "[gpu_track +$(( SECONDS - T0 ))s] $*" | tee -a "$LOG"; }
nowarp() { grep --line-buffered -v -i warp; }
trained_min() { python3 -c "import json, sys
try: print(json.load(open('$RUN/train_state.json'))['train_seconds'] / 60)
except OSError: print(0.0)"; }

{ nvidia-smi -L; echo "commit $(git rev-parse HEAD)"; python3 -c "import jax, flax, optax, mujoco, numpy; from mujoco import mjx
print('jax', jax.__version__, 'flax', flax.__version__, 'optax', optax.__version__, 'mujoco', mujoco.__version__, 'numpy', numpy.__version__)
print(jax.devices())"; } 2>&1 | nowarp | tee -a "$LOG"
if [ ! -d "$JAX_COMPILATION_CACHE_DIR" ] && [ -f .carry/jax_cache.tgz ]; then
  mkdir -p "$JAX_COMPILATION_CACHE_DIR" && tar xzf .carry/jax_cache.tgz -C "$JAX_COMPILATION_CACHE_DIR" && say "compile cache from .carry"
fi
if [ ! -d "$RUN" ] && [ -f .carry/track_run.tgz ]; then
  mkdir -p "$(dirname "$RUN")" && tar xzf .carry/track_run.tgz -C "$(dirname "$RUN")" && say "run folder from .carry"
fi
[ -d "$RUN" ] && say "resuming $RUN at $(trained_min) min"

if [ -n "${BENCH_ENVS:-}" ]; then
  say "bench at $BENCH_ENVS envs"
  # 2 solver / 4 line-search iterations: what the tracker trains with below
  timeout "${BENCH_MAX_S:-330}" python3 -m inferact bench --backend mjx --envs "$BENCH_ENVS" --steps "${BENCH_STEPS:-50}" \
    --ppo-iterations "${BENCH_PPO_ITERS:-3}" --iterations 2 --ls-iterations 4 --out "$OUT/bench.json" 2>&1 | nowarp | tee -a "$LOG"
fi

save_run() { tar czf "$OUT/track_run.tgz" -C "$(dirname "$RUN")" "$(basename "$RUN")" && say "run folder saved: $(du -h "$OUT/track_run.tgz" | cut -f1)"; }

train_to() {  # $1: total training minutes to reach, or "end" (as far as the deadline allows)
  local target=$1 budget want call_s minutes
  shift
  budget=$(( $(left) - RESERVE_S ))
  if [ "$target" = end ]; then want=$budget; else want=$(python3 -c "print(int(($target - $(trained_min)) * 60 + 60))"); fi
  call_s=$(( want < budget ? want : budget ))
  if [ "$call_s" -lt 90 ]; then say "no time to train to $target min (${call_s}s)"; return 1; fi
  # --minutes counts from the start of PPO (compile included); setup before it and the final
  # in-training evaluation after it take up to about a minute more.
  minutes=$(python3 -c "print(round(max(0.5, $call_s / 60 - 1.0), 2))")
  say "train $RUN for $minutes min (to $target)"
  ( while sleep 30; do cp "$RUN/metrics.jsonl" "$OUT/" 2>/dev/null; done ) &
  local copier=$!
  timeout "$call_s" python3 -m inferact track train --motion "$@" --layout auto --preset paper --seed 0 --out "$RUN" \
    --minutes "$minutes" --quiet --set env.backend=mjx env.physics.iterations=2 env.physics.ls_iterations=4 eval_interval=40 \
    ppo.checkpoint_env_state=false ppo.keep_checkpoints=1 ${TRACK_SET:-} 2>&1 | nowarp | tee -a "$LOG"
  kill "$copier" 2>/dev/null
  cp "$RUN/metrics.jsonl" "$OUT/" 2>/dev/null
  save_run
}

evaluate() {
  local at
  at=$(python3 -c "print(f'{$(trained_min):.1f}')")
  say "evaluate $RUN at $at min"
  timeout $(( $(left) > 30 ? $(left) - 15 : 15 )) python3 -m inferact track eval "$RUN" --rollouts "${EVAL_ROLLOUTS:-16}" --json \
    2>> "$LOG" | sed -n '/^{/,$p' > "$OUT/eval_${at}min.json"  # mujoco prints its warp notice on stdout
  python3 -c "import json; d = json.load(open('$OUT/eval_${at}min.json')); print('eval at $at min: tracking', d['tracking_score'], 'success', d['success_rate'])" 2>&1 | tee -a "$LOG"
}

MOTIONS=("$@")
set -- ${MARKS:-end}
while [ $# -gt 0 ]; do
  mark=$1; shift
  RESERVE_S=$EVAL_RESERVE_S; [ "${1:-}" = noeval ] && RESERVE_S=30  # tarballs only
  train_to "$mark" "${MOTIONS[@]}" || break
  if [ "${1:-}" = noeval ]; then break; fi
  evaluate
done

if [ -d "$JAX_COMPILATION_CACHE_DIR" ]; then
  tar czf "$OUT/jax_cache.tgz" -C "$JAX_COMPILATION_CACHE_DIR" . && say "compile cache saved: $(du -h "$OUT/jax_cache.tgz" | cut -f1)"
fi
say "done"
ls -la "$OUT" | tee -a "$LOG"
