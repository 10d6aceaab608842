#!/usr/bin/env bash
# One device call that uses the lent machine's host CPUs, not its GPU: cpu-preset tracker or layout runs on the
# native MuJoCo backend with JAX on the CPU (the same code path as the 2-core CPU cells), several side by side,
# each pinned to its own share of the cores. For diagnoses that would take the 2-core machine an hour per run.
# Usage on the device, from the repo root holding .whl/ and the inputs:
#   DEADLINE_S=540 bash scripts/device_native.sh NAME "track|layout ARGS" [NAME "track|layout ARGS" ...]
# e.g. bash scripts/device_native.sh sofa "track --motion .data/motions/armchair.npy --crop auto --layout L.json"
# Each run trains with `inferact track|layout train ARGS --preset cpu --seed 0 --out /tmp/native/NAME` for as long
# as the deadline allows (less EVAL_RESERVE_S), then `track|layout eval`. Back in $OUT: run.log, NAME.tgz (the
# run folder), NAME_eval.json. Knobs: SET (--set overrides for every run; ARGS must hold no --set of its own, since the last --set
# of a command line wins), SEED (0), EVAL_RESERVE_S (120), EVAL_ROLLOUTS (16).
# The call's files (tracked tree + carry) must stay under 64 MiB: with results/ at ~42 MB (Dec 2026) leave the
# mujoco_studio wheel (viewer only; `import mujoco` and native physics run without it) out of .whl/ for such calls;
# with a run's tarball in .carry/native (~11 MB) also carry a mujoco_mjx wheel rebuilt without mujoco/mjx/test_data/
# (6.3 of its 7.3 MB; pip installs it with --no-deps as it is). With results/ at ~44.5 MB (late Dec 2026) a resumed
# layout call did not fit even so: that wheel, .data cut to one clip and the 10.3 MB tarball without tensorboard/
# came to 64.5 MiB, so such a call needs ~0.5 MB more taken out first. Since the trainable Table 1 cells (three of
# ~10 MB, suite --trainable) the tracked tree alone is ~70-80 MB: leave the results a call does not read here with
# `bash scripts/gpu_source.sh --omit PATH...` before it (and `--restore` after; see that script). A run continues where an earlier
# call left it when .carry/native/NAME.tgz (that call's NAME.tgz, carried back) exists: the same ARGS resume it.
set -uo pipefail
T0=$SECONDS
DEADLINE_S=${DEADLINE_S:-540}
EVAL_RESERVE_S=${EVAL_RESERVE_S:-120}
LOG=$OUT/run.log
source scripts/gpu_env.sh || exit 1
export JAX_PLATFORMS=cpu  # the CPU path: native physics through host callbacks, PPO in XLA on the CPU
say() { echo "[device_native +$(( SECONDS - T0 ))s] $*" | tee -a "$LOG"; }
nowarp() { grep --line-buffered -v -i warp; }

NAMES=(); ARGS=()
while [ $# -ge 2 ]; do NAMES+=("$1"); ARGS+=("$2"); shift 2; done
[ ${#NAMES[@]} -ge 1 ] || { echo "usage: device_native.sh NAME \"ARGS\" [NAME \"ARGS\" ...]"; exit 2; }
CORES=$(nproc); SHARE=$(( CORES / ${#NAMES[@]} ))
{ lscpu | grep -E "Model name|^CPU\(s\)"; echo "commit ${INFERACT_SOURCE_COMMIT:-$(git rev-parse HEAD)}"
  python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"; } 2>&1 | nowarp | tee -a "$LOG"
MINUTES=$(python3 -c "print(round(max(0.5, ($DEADLINE_S - $EVAL_RESERVE_S - $(( SECONDS - T0 ))) / 60 - 1.5), 2))")
say "${#NAMES[@]} runs x $SHARE cores, $MINUTES training minutes each"

mkdir -p /tmp/native
for n in "${NAMES[@]}"; do
  if [ -f ".carry/native/$n.tgz" ]; then tar xzf ".carry/native/$n.tgz" -C /tmp/native && say "$n: resuming the carried run"; fi
done

# Every 60 s each run's folder without its checkpoints (metrics, windows, layouts: a few MB) goes to $OUT: a call
# killed at its limit (everything of it is killed at once, no trap runs) still returns its curve. The limit is
# timeout_s or the session's device time left after the machine's start, whichever is less: keep DEADLINE_S inside it.
( while sleep 60; do for n in "${NAMES[@]}"; do
    [ -d "/tmp/native/$n" ] && tar czf "$OUT/${n}_progress.tgz.tmp" -C /tmp/native --exclude=checkpoints \
      --exclude=layout_checkpoints --exclude=tensorboard "$n" 2>/dev/null && mv "$OUT/${n}_progress.tgz.tmp" "$OUT/${n}_progress.tgz"
  done; done ) &
SNAP=$!

PIDS=()
for i in "${!NAMES[@]}"; do
  first=$(( i * SHARE )); last=$(( first + SHARE - 1 ))
  read -r cmd rest <<< "${ARGS[$i]}"
  case $cmd in track|layout) ;; *) echo "run ${NAMES[$i]}: ARGS must start with track or layout, got '$cmd'"; exit 2;; esac
  # rest is split on purpose: it is one command line's worth of train flags
  # shellcheck disable=SC2086
  ( taskset -c "$first-$last" timeout $(( DEADLINE_S - EVAL_RESERVE_S )) python3 -m inferact "$cmd" train $rest \
      --preset cpu --seed "${SEED:-0}" --out "/tmp/native/${NAMES[$i]}" --minutes "$MINUTES" --quiet \
      --set env.threads=$SHARE ${SET:-} 2>&1 | nowarp | sed "s/^/[${NAMES[$i]}] /" >> "$LOG"
    taskset -c "$first-$last" timeout $(( DEADLINE_S - (SECONDS - T0) - 10 )) python3 -m inferact "$cmd" eval \
      "/tmp/native/${NAMES[$i]}" --rollouts "${EVAL_ROLLOUTS:-16}" --json 2>> "$LOG" | sed -n '/^{/,$p' > "$OUT/${NAMES[$i]}_eval.json"
    # only the latest checkpoint of each kind travels back (a file from $OUT may hold 16 MiB; one is about 11 MB)
    for d in checkpoints layout_checkpoints; do
      ls -d "/tmp/native/${NAMES[$i]}/$d"/ckpt_* 2>/dev/null | sort | head -n -1 | xargs -r rm -rf
    done
    tar czf "$OUT/${NAMES[$i]}.tgz" -C /tmp/native "${NAMES[$i]}" ) &
  PIDS+=($!)
done
wait "${PIDS[@]}"
kill "$SNAP" 2>/dev/null
for n in "${NAMES[@]}"; do
  # track eval writes one record, layout eval a list of them (one per motion)
  python3 -c "import json; d = json.load(open('$OUT/${n}_eval.json')); rs = d.get('records') or [d]
for r in rs: print('$n:', r.get('motion', ''), 'tracking', r['tracking_score'], 'success', r.get('success_rate', r.get('success')))" 2>&1 | tee -a "$LOG"
done
say "done"
