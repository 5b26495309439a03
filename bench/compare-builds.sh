#!/usr/bin/env bash
# Interleaved A/B runs of two bench_winner binaries (say, main's and a change's), with the median
# and best time of each benchmark and the ratio of the medians. On a shared machine whose speed
# drifts from minute to minute, this is the comparison to trust: both binaries see the same drift.
#
#   bench/compare-builds.sh OLD_BENCH NEW_BENCH [FILTER] [ROUNDS]
#   e.g. git worktree add /tmp/base main && (cd /tmp/base && scripts/build.sh)
#        bench/compare-builds.sh /tmp/base/build/bench/bench_winner build/bench/bench_winner \
#          'Lookahead/neurons:(900|2500)/dim:12' 6
set -euo pipefail
if [ $# -lt 2 ]; then
  sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
fi
old=$1 new=$2 filter=${3:-.} rounds=${4:-5}
for b in "$old" "$new"; do
  [ -x "$b" ] || { echo "compare-builds: $b is not an executable" >&2; exit 2; }
done
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "compare-builds: ROUNDS must be a positive integer, not '$rounds'" >&2; exit 2; }
log=$(mktemp)
trap 'rm -f "$log"' EXIT
for ((i = 1; i <= rounds; ++i)); do
  for side in old new; do
    b=$([ $side = old ] && echo "$old" || echo "$new")
    "$b" --benchmark_min_time=0.1 --benchmark_filter="$filter" --benchmark_format=csv 2>/dev/null |
      awk -F, -v side=$side '$1 ~ /^"BM_/ {
        gsub(/"/, "", $1); f = ($5 == "us") ? 1e3 : ($5 == "ms") ? 1e6 : ($5 == "s") ? 1e9 : 1
        print side, $1, $3 * f }' >> "$log"
  done
done
[ -s "$log" ] || { echo "compare-builds: no benchmark matched '$filter'" >&2; exit 1; }
python3 - "$log" "$rounds" <<'PY'
import collections, statistics, sys
times = collections.defaultdict(list)
for line in open(sys.argv[1]):
    side, name, ns = line.split()
    times[(name, side)].append(float(ns))
names = sorted({name for name, _ in times})
print(f"{sys.argv[2]} interleaved rounds; times in ns per iteration (real time)")
print(f"{'benchmark':52s} {'old median':>11s} {'old best':>10s} {'new median':>11s} {'new best':>10s} {'new/old':>8s}")
for name in names:
    o, n = times[(name, "old")], times[(name, "new")]
    if not o or not n:
        continue
    ratio = statistics.median(n) / statistics.median(o)
    print(f"{name:52s} {statistics.median(o):11.0f} {min(o):10.0f} {statistics.median(n):11.0f} {min(n):10.0f} {ratio:8.3f}")
PY
