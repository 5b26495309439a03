#!/usr/bin/env bash
# hgg's SOM against R kohonen (Debian r-cran-kohonen) on the same work: the same preprocessed
# MSR-P2 frames (hgg preprocess defaults), the same 50x50 rectangular map, the same initial
# codebook, the same number of epochs, linear schedules alpha 0.05 -> 0.01 and radius 25 -> 1,
# Gaussian neighbourhood exp(-d^2 / 2r^2) over Euclidean grid distance.
#   online: hgg 1 thread vs kohonen mode="online" (single-threaded)
#   batch:  hgg batch on 2 threads vs kohonen mode="pbatch", cores = 2
# Prints both wall times and their ratio, each from one run of this script.
#
#   bench/compare-kohonen.sh [EPOCHS_ONLINE] [EPOCHS_BATCH]     (defaults 5 and 20)
set -euo pipefail
cd "$(dirname "$0")/.."
epochs_online=${1:-5}
epochs_batch=${2:-20}
scripts/install-deps.sh
if ! dpkg-query -W -f='${Status}' r-cran-kohonen 2>/dev/null | grep -q "install ok installed"; then
  echo "compare-kohonen: installing r-cran-kohonen" >&2
  sudo_cmd=(); [ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends r-cran-kohonen >/dev/null
fi
scripts/build.sh >/dev/null
data_args=()
[ -n "${HGG_DATA:-}" ] && data_args=(--data "$HGG_DATA")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
build/hgg preprocess --dataset msr --subset P2 "${data_args[@]}" -o "$work/frames.npy" >/dev/null
build/hgg preprocess --dataset msr --subset P2 "${data_args[@]}" -o "$work/frames.csv" >/dev/null

seconds() { grep '^seconds=' | cut -d= -f2; }
hgg_online=$(build/bench/som_bench "$work/frames.npy" 50 50 "$epochs_online" online 1 25 1 0 "$work/init.csv" | seconds)
hgg_batch=$(build/bench/som_bench "$work/frames.npy" 50 50 "$epochs_batch" batch 2 25 1 0 | seconds)

cat > "$work/kohonen.R" <<'RSCRIPT'
suppressMessages(library(kohonen))
args <- commandArgs(trailingOnly = TRUE)
frames <- read.csv(args[1])
data <- as.matrix(frames[, -(1:5)])
init <- as.matrix(read.csv(args[2], header = FALSE))
grid <- somgrid(50, 50, "rectangular", neighbourhood.fct = "gaussian")
set.seed(0)
online <- system.time(som(data, grid, rlen = as.integer(args[3]), alpha = c(0.05, 0.01),
                          radius = c(25, 1), mode = "online", init = init, keep.data = FALSE))
pbatch <- system.time(som(data, grid, rlen = as.integer(args[4]), radius = c(25, 1),
                          mode = "pbatch", cores = 2, init = init, keep.data = FALSE))
cat(sprintf("online=%.6f\npbatch=%.6f\n", online[["elapsed"]], pbatch[["elapsed"]]))
RSCRIPT
r_out=$(Rscript "$work/kohonen.R" "$work/frames.csv" "$work/init.csv" "$epochs_online" "$epochs_batch")
k_online=$(echo "$r_out" | grep '^online=' | cut -d= -f2)
k_pbatch=$(echo "$r_out" | grep '^pbatch=' | cut -d= -f2)
rows=$(($(wc -l < "$work/frames.csv") - 1))

echo "same work: MSR-P2 preprocessed frames ($rows x 60), 50x50 SOM, same initial codebook"
printf '%-34s %10s %10s %8s\n' "comparison" "hgg s" "kohonen s" "ratio"
awk -v e="$epochs_online" -v h="$hgg_online" -v k="$k_online" 'BEGIN { printf "%-34s %10.2f %10.2f %7.1fx\n", "online, " e " epochs, 1 thread", h, k, k / h }'
awk -v e="$epochs_batch" -v h="$hgg_batch" -v k="$k_pbatch" 'BEGIN { printf "%-34s %10.2f %10.2f %7.1fx\n", "batch vs pbatch, " e " epochs, 2 cores", h, k, k / h }'
