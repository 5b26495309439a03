#!/usr/bin/env bash
# Wall time of one experiment under mpirun with 1, 2, ... MAX_RANKS ranks, one core each
# (OMP_NUM_THREADS=1, --jobs 1), each run into a fresh directory, the rank counts interleaved
# over ROUNDS rounds so that all see the same drift of a shared machine. Prints each count's
# median wall time, its speed-up over 1 rank, whether its run files equal 1 rank's, and the bound
# on the speed-up past this machine: the sum of the jobs' times over the longest job's (no
# number of ranks finishes before the longest job does).
#
#   bench/mpi-scaling.sh [EXPERIMENT] [MAX_RANKS] [ROUNDS] [QUICK]
#   defaults: ablation 3 1 50 (HGG_QUICK=50: every epoch count divided by 50, two folds; 0 for
#   the whole experiment, which is hours)
set -euo pipefail
cd "$(dirname "$0")/.."
experiment=${1:-ablation} max_ranks=${2:-3} rounds=${3:-1} quick=${4:-50}
for n in "$max_ranks" "$rounds"; do
  [[ "$n" =~ ^[1-9][0-9]*$ ]] || { echo "mpi-scaling: MAX_RANKS and ROUNDS must be positive integers" >&2; exit 2; }
done
[[ "$quick" =~ ^[0-9]+$ ]] || { echo "mpi-scaling: QUICK must be a non-negative integer" >&2; exit 2; }
hgg=build/hgg
[ -x "$hgg" ] || { echo "mpi-scaling: no $hgg (scripts/build.sh)" >&2; exit 2; }
command -v mpirun >/dev/null || { echo "mpi-scaling: no mpirun (scripts/install-deps.sh)" >&2; exit 2; }
export OMP_NUM_THREADS=1
[ "$quick" -gt 0 ] && export HGG_QUICK=$quick || unset HGG_QUICK
[ "$(id -u)" -eq 0 ] && export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
times=$work/times
for ((r = 1; r <= rounds; ++r)); do
  for ((n = 1; n <= max_ranks; ++n)); do
    out=$work/r$r-n$n
    t0=$(date +%s.%N)
    mpirun --oversubscribe -np "$n" "$hgg" experiment "$experiment" -o "$out" -q --jobs 1 >/dev/null
    t1=$(date +%s.%N)
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
    echo "$n $r $wall" >> "$times"
    echo "round $r, $n rank(s): $wall s" >&2
  done
done
python3 - "$work" "$times" "$max_ranks" "$rounds" "$experiment" "$quick" <<'PY'
import collections, json, pathlib, statistics, sys
work, times_file = pathlib.Path(sys.argv[1]), sys.argv[2]
max_ranks, rounds, experiment, quick = int(sys.argv[3]), int(sys.argv[4]), sys.argv[5], sys.argv[6]
walls = collections.defaultdict(list)
for line in open(times_file):
    n, r, s = line.split()
    walls[int(n)].append(float(s))

def runs(directory):
    out = {}
    for p in sorted((directory / "runs").rglob("*.json")):
        j = json.loads(p.read_text())
        seconds = j.pop("seconds")
        out[str(p.relative_to(directory))] = (j, seconds["total"])
    return out

one = runs(work / "r1-n1")
job_seconds = sorted((s for _, s in one.values()), reverse=True)
base = statistics.median(walls[1])
print(f"{experiment}{f' (HGG_QUICK={quick})' if quick != '0' else ''}: {len(one)} jobs, "
      f"{rounds} round(s), one core a rank (OMP_NUM_THREADS=1)")
print(f"{'ranks':>5} {'median wall s':>14} {'speed-up':>9} {'run files = 1 rank':>19}")
for n in range(1, max_ranks + 1):
    same = all({k: v[0] for k, v in runs(work / f"r{r}-n{n}").items()} ==
               {k: v[0] for k, v in one.items()} for r in range(1, rounds + 1))
    m = statistics.median(walls[n])
    print(f"{n:>5} {m:>14.1f} {base / m:>9.2f} {'yes' if same else 'NO':>19}")
total, longest = sum(job_seconds), job_seconds[0]
print(f"jobs' times at 1 rank: sum {total:.1f} s, longest {longest:.1f} s: past this machine the "
      f"speed-up is at most {total / longest:.1f} (the longest job), with ranks <= cores")
PY
