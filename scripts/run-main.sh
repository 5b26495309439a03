#!/usr/bin/env bash
# Installs dependencies, builds, and runs the main job on the default data
# (--data / $HGG_DATA / ../shared/datasets): inspects the three datasets, writes the preprocessed
# MSR-P1 frames, then trains the growing-grid model on MSR-P1 (rand25, seed 0, the paper's
# parameters) and evaluates it on the held-out quarter; finally runs the florence-loso experiment
# (an honest protocol: GG, SOM and the baselines over the ten subjects, about 3 minutes on 2 cores)
# and writes its report. Everything goes to out/.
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
build/hgg preprocess --dataset msr --subset P1 "${data_args[@]}" --force -o out/msr-p1-preprocessed.csv
echo
build/hgg train --dataset msr --subset P1 --protocol rand25 --seed 0 "${data_args[@]}" \
  --force -o out/msr-p1-pyramid.hgg
echo
build/hgg eval --model out/msr-p1-pyramid.hgg --dataset msr --subset P1 "${data_args[@]}" \
  --force -o out/msr-p1-pyramid-eval
echo
build/hgg train --dataset msr --subset P1 --protocol rand25 --seed 0 --arch gg "${data_args[@]}" \
  --log out/msr-p1-gg-log.csv --force -o out/msr-p1-gg.hgg
echo
build/hgg eval --model out/msr-p1-gg.hgg --dataset msr --subset P1 "${data_args[@]}" \
  --force -o out/msr-p1-gg-eval
echo
build/hgg experiment florence-loso "${data_args[@]}" --jobs "$(nproc)" --force -o out/florence-loso
