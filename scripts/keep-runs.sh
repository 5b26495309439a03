#!/usr/bin/env bash
# Copies what docs/RESULTS.md is made from out of results directories (hgg experiment -o DIR)
# into docs/runs/NAME/: experiment.json, timing.json (when the experiment finished) and runs/.
# That is all `hgg report --markdown` reads and all `hgg experiment --resume` needs, so the page
# can be rebuilt, and an experiment continued, from a clone. Models, splits and figures are left
# out (they are rebuilt from these). An existing docs/runs/NAME is replaced only once the copy is
# complete.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { echo "usage: scripts/keep-runs.sh RESULTS_DIR..." >&2; exit 2; }
for dir in "$@"; do
  if [ ! -f "$dir/experiment.json" ] || [ ! -d "$dir/runs" ]; then
    echo "keep-runs: $dir is not a results directory (no experiment.json and runs/)" >&2
    exit 1
  fi
  name=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["spec"]["name"])' \
    "$dir/experiment.json")
  case "$name" in ''|*/*|.*) echo "keep-runs: $dir: unusable experiment name '$name'" >&2; exit 1;; esac
  target="docs/runs/$name"
  staging=$(mktemp -d "docs/runs/.$name.tmp-XXXXXX" 2>/dev/null || { mkdir -p docs/runs; mktemp -d "docs/runs/.$name.tmp-XXXXXX"; })
  cp "$dir/experiment.json" "$staging/"
  [ -f "$dir/timing.json" ] && cp "$dir/timing.json" "$staging/"
  cp -r "$dir/runs" "$staging/runs"
  rm -rf "$target"
  mv "$staging" "$target"
  echo "kept $dir -> $target ($(find "$target/runs" -name '*.json' | wc -l) runs$([ -f "$target/timing.json" ] || echo ', unfinished'))"
done
