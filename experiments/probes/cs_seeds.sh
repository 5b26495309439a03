#!/bin/bash
# How much a single cross-subject split's test accuracy moves with the model's seed alone.
#
#   experiments/probes/cs_seeds.sh [HGG] [SEEDS] [SUBSETS]
#
# HGG: the hgg binary (default build/hgg); SEEDS: how many model seeds, 0 ... SEEDS-1 (default
# 5); SUBSETS: MSRAction3D subsets, comma-separated (default AS1,AS2,AS3,cvpr12). For each
# subset, the pyramid at its defaults trained on the cs split's training subjects (1, 3, 5, 7,
# 9: the split does not depend on the seed) with each seed, scored on the test subjects; prints
# every seed's accuracy, their mean and standard deviation. Seed 0 is the honest experiment's
# run. A report of the spread, not a choice: nothing is selected by it. Reads the data as
# hgg does (--data, $HGG_DATA, ../shared/datasets); writes models only into a temporary directory.
set -euo pipefail
hgg=${1:-build/hgg}
seeds=${2:-5}
subsets=${3:-AS1,AS2,AS3,cvpr12}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for subset in ${subsets//,/ }; do
  accuracies=()
  for ((seed = 0; seed < seeds; ++seed)); do
    "$hgg" train -q --dataset msr --subset "$subset" --protocol cs --seed "$seed" \
      -o "$work/model.hgg" --force >/dev/null
    line=$("$hgg" eval --model "$work/model.hgg" --dataset msr --subset "$subset" --protocol cs |
      grep -m1 '^accuracy')
    accuracies+=("$(echo "$line" | awk '{print $2}' | tr -d '%')")
  done
  printf '%s' "$subset:"
  printf ' %s' "${accuracies[@]}"
  printf '%s\n' "${accuracies[@]}" | awk '{s += $1; q += $1 * $1; n += 1}
    END {m = s / n; sd = n > 1 ? sqrt((q - n * m * m) / (n - 1)) : 0;
         printf "  mean %.2f, sd %.2f over %d seeds\n", m, sd, n}'
done
