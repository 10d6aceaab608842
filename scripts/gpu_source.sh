#!/usr/bin/env bash
# Here, before a device call: write .carry/source ("COMMIT TREE" of HEAD) for scripts/gpu_env.sh to verify there,
# refusing a checkout whose travelling files differ from HEAD (commit first).
set -euo pipefail
if [ -n "$(git status --porcelain)" ]; then echo "gpu_source: the checkout differs from HEAD; commit first" >&2; exit 1; fi
mkdir -p .carry && echo "$(git rev-parse HEAD) $(git rev-parse 'HEAD^{tree}')" > .carry/source && cat .carry/source
