#!/usr/bin/env bash
# One device call: benchmark, then train (or continue) the tracker on the real sit / lie / walk clips.
# Usage on the GPU machine: bash scripts/gpu_track.sh MINUTES [bench]
# The run folder travels as one tarball ($OUT/track_run.tgz; $OUT keeps only 2 folder levels),
# and is unpacked from .carry/track_run.tgz when present so training resumes.
set -uo pipefail
MINUTES=${1:-5}
source scripts/gpu_env.sh || exit 1
nvidia-smi -L
RUN=runs/track/tracker/real3/s0
if [ -f .carry/track_run.tgz ]; then tar xzf .carry/track_run.tgz; fi
if [ "${2:-}" = bench ]; then
  python -m inferact bench --envs 8192,16384 --steps 50 --ppo-iterations 3 --out $OUT/bench_h100.json 2>&1 | grep -v -i warp | tee $OUT/bench.log
fi
python -m inferact track train --motion .data/motions/armchair.npy .data/motions/lie_down.npy .data/motions/walk.npy \
  --preset paper --seed 0 --out $RUN --minutes "$MINUTES" --quiet \
  --set ppo.checkpoint_env_state=false ppo.log_interval=5 eval_interval=40 ppo.learning_rate=1e-4 env.solver_iterations=2 env.ls_iterations=4 2>&1 | grep -v -i warp | tee $OUT/track.log
tar czf $OUT/track_run.tgz $RUN
cp $RUN/summary.json $RUN/learning_curve.csv $OUT/ 2>/dev/null
ls -la $OUT
