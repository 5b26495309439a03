#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang 14, AddressSanitizer + UBSan, build-fuzz/) and runs
# each one from a fresh seed corpus (fuzz/make_seeds.cpp: excerpts of the real datasets, files hgg
# writes, the shipped experiments). Fails if any target crashes, leaks, times out or runs out of
# memory; the input that did it is left in build-fuzz/fuzz/crashes/.
#
#   scripts/fuzz.sh                        every target for 30 s (CI)
#   scripts/fuzz.sh --seconds 600 model    one target for ten minutes
#   scripts/fuzz.sh --runs 1000000 --seconds 1800
#                                          each target until 10^6 executions or 30 minutes,
#                                          whichever comes first (docs/RELIABILITY.md)
#
# Options: --seconds N (time budget per target), --runs N (executions per target; with
# --seconds, whichever ends first), --jobs N (targets in parallel; default: the number of
# cores). The corpus each target grows is kept in build-fuzz/fuzz/corpus/TARGET and reused by the
# next run; the table of executions is left in build-fuzz/fuzz/logs/summary.txt. The seeds'
# real files come from $HGG_DATA, else ../shared/datasets.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=0 runs=0 jobs=$(nproc) targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ "$seconds" -gt 0 ] || [ "$runs" -gt 0 ] || seconds=30
data=${HGG_DATA:-../shared/datasets}
[ -d "$data" ] || { echo "fuzz.sh: no data directory $data (set HGG_DATA)" >&2; exit 2; }

build=build-fuzz
if [ ! -f "$build/build.ninja" ]; then
  CXX=clang++-14 cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" -DHGG_FUZZ=ON -DHGG_NATIVE=OFF -DHGG_BUILD_TESTS=OFF \
    -DHGG_BUILD_BENCHMARKS=OFF -DHGG_BUILD_PYTHON=OFF -DHGG_MPI=OFF >/dev/null
fi
mapfile -t all < "$build/fuzz/targets.txt"
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
for t in "${targets[@]}"; do
  printf '%s\n' "${all[@]}" | grep -qx "$t" || { echo "fuzz.sh: no target $t (known: ${all[*]})" >&2; exit 2; }
done
cmake --build "$build" --parallel "$(nproc)" --target make_seeds "${targets[@]/#/fuzz_}"

out=$build/fuzz
rm -rf "$out/seeds"
mkdir -p "$out/corpus" "$out/crashes" "$out/logs"
for t in "${targets[@]}"; do rm -f "$out/logs/$t.log"; done  # other targets' logs stay
"$out/make_seeds" "$out/seeds" "$data" experiments

# No allocation stacks unless the caller asks for them: recording one per malloc halves the
# executions per second. A finding is then rerun with full reports: build-fuzz/fuzz/fuzz_T FILE.
export ASAN_OPTIONS=${ASAN_OPTIONS:-malloc_context_size=0}

run_one() {
  local t=$1 dict=() budget
  case "$t" in
    topology|split|experiment|config|set) dict=(-dict=fuzz/json.dict) ;;
    model|model_payload) ;;
    *) dict=(-dict=fuzz/text.dict) ;;
  esac
  budget=()
  if [ "$runs" -gt 0 ]; then budget+=(-runs="$runs"); fi
  if [ "$seconds" -gt 0 ]; then budget+=(-max_total_time="$seconds"); fi
  mkdir -p "$out/corpus/$t"
  # The scratch files of every target live in a directory of its own under $TMPDIR.
  if "$out/fuzz_$t" "$out/corpus/$t" "$out/seeds/$t" "${dict[@]}" "${budget[@]}" \
      -max_len=65536 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      -artifact_prefix="$out/crashes/$t-" >"$out/logs/$t.log" 2>&1; then
    echo "ok $t"
  else
    echo "FAILED $t"
  fi
}
export -f run_one
export out runs seconds
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'run_one {}' | tee "$out/logs/status"

summary() {
printf '%-18s %12s %10s %8s %s\n' target executions "exec/s" corpus result
for t in "${targets[@]}"; do
  log=$out/logs/$t.log
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  corpus=$(find "$out/corpus/$t" -type f | wc -l)
  if grep -qx "ok $t" "$out/logs/status"; then result=ok; else result="FAILED (see $log)"; fi
  printf '%-18s %12s %10s %8s %s\n' "$t" "$execs" "$rate" "$corpus" "$result"
done
}
echo
{ echo "commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet 2>/dev/null || echo ' (modified)'), runs ${runs}, seconds ${seconds}, ASAN_OPTIONS=$ASAN_OPTIONS"
  summary; } | tee "$out/logs/summary.txt"
cp "$out/logs/summary.txt" "$out/logs/summary-$(date +%Y%m%d-%H%M%S).txt"  # one per run, kept
if grep -q FAILED "$out/logs/summary.txt"; then
  echo "fuzz.sh: a target failed; its input is in $out/crashes/" >&2
  for t in "${targets[@]}"; do grep -qx "ok $t" "$out/logs/status" || tail -40 "$out/logs/$t.log" >&2; done
  exit 1
fi
