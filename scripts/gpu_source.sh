#!/usr/bin/env bash
# Here, before a device call: write .carry/source ("COMMIT TREE" of HEAD) for scripts/gpu_env.sh to verify there,
# refusing a checkout whose travelling files differ from HEAD (commit first).
#   bash scripts/gpu_source.sh                  # everything tracked travels
#   bash scripts/gpu_source.sh --omit PATH...   # these tracked paths stay here for the next call
#   bash scripts/gpu_source.sh --restore        # after the call: the omitted paths are tracked again
# --omit is for a working tree over the device's 64 MiB (published cells' checkpoints): a call that reads none of
# PATH (e.g. a suite extending one cell, every other cell omitted) sends HEAD less PATH. The paths leave the index
# (`git rm --cached`, the files stay on disk) and are listed in .git/info/exclude, so they neither travel nor show
# as untracked; TREE is then HEAD's tree less PATH, so gpu_env.sh still verifies that what travelled is exactly
# the commit's code. Until --restore the index holds their removal: commit nothing in between.
set -euo pipefail
EXCLUDE=$(git rev-parse --git-path info/exclude)
BEGIN="# gpu_source omit begin (removed by gpu_source.sh --restore)"
END="# gpu_source omit end"
omitted() { [ -f "$EXCLUDE" ] && sed -n "/^$BEGIN\$/,/^$END\$/p" "$EXCLUDE" | sed '1d;$d' | sed 's|^/||'; }

if [ "${1:-}" = "--restore" ]; then
  mapfile -t paths < <(omitted || true)
  [ ${#paths[@]} -gt 0 ] || { echo "gpu_source: nothing omitted"; exit 0; }
  git reset -q HEAD -- "${paths[@]}"
  sed -i "/^$BEGIN\$/,/^$END\$/d" "$EXCLUDE"
  [ -z "$(git status --porcelain)" ] || { echo "gpu_source: after --restore the checkout still differs from HEAD:" >&2; git status --short >&2; exit 1; }
  echo "gpu_source: restored ${#paths[@]} path(s)"
  exit 0
fi
[ -z "$(omitted || true)" ] || { echo "gpu_source: paths are still omitted from an earlier call; run --restore first" >&2; exit 1; }
if [ -n "$(git status --porcelain)" ]; then echo "gpu_source: the checkout differs from HEAD; commit first" >&2; exit 1; fi
tree=$(git rev-parse 'HEAD^{tree}')
if [ "${1:-}" = "--omit" ]; then
  shift
  [ $# -ge 1 ] || { echo "usage: gpu_source.sh --omit PATH..." >&2; exit 2; }
  for p in "$@"; do [ -n "$(git ls-files -- "$p")" ] || { echo "gpu_source: $p holds no tracked file" >&2; exit 2; }; done
  count=$(git ls-files -- "$@" | wc -l)
  index=$(mktemp); trap 'rm -f "$index"' EXIT
  GIT_INDEX_FILE=$index git read-tree HEAD
  GIT_INDEX_FILE=$index git rm -r -q --cached -- "$@"
  tree=$(GIT_INDEX_FILE=$index git write-tree)
  git rm -r -q --cached -- "$@"
  mkdir -p "$(dirname "$EXCLUDE")"
  { echo "$BEGIN"; for p in "$@"; do echo "/${p%/}"; done; echo "$END"; } >> "$EXCLUDE"
  echo "gpu_source: $count tracked files stay here until --restore ($(du -sch "$@" | tail -1 | cut -f1))"
fi
mkdir -p .carry && echo "$(git rev-parse HEAD) $tree" > .carry/source && cat .carry/source
