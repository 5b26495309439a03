#!/usr/bin/env bash
# Installs dependencies, builds, and runs the main job on the default data
# (--data / $HGG_DATA / ../shared/datasets): inspects the three datasets and writes the
# preprocessed MSR-P1 frames to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
data_args=()
[ -n "${HGG_DATA:-}" ] && data_args=(--data "$HGG_DATA")
mkdir -p out
for dataset in msr utkinect florence; do
  build/hgg inspect --dataset "$dataset" "${data_args[@]}" --ego
  echo
done
build/hgg preprocess --dataset msr --subset P1 "${data_args[@]}" --dynamics 1 --force -o out/msr-p1-preprocessed.csv
