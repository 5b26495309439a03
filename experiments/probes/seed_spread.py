#!/usr/bin/env python3
"""The three-seed screening rule's numbers from a nested-selection results directory.

    experiments/probes/seed_spread.py DIR [METHOD]

DIR is `hgg experiment NAME -o DIR` (or docs/runs/NAME) of an experiment whose `select` ran each
variant over several seeds per inner fold (`select.METHOD.seeds`). For each condition and variant
it prints the inner accuracy (mean over the seeds and the runs) and, in brackets, the spread: the
range of that variant's seeds, averaged over the runs. Then, against the first variant, each
other variant's gain per condition, the mean gain, the mean spread over every condition and
variant, and the gains' standard deviation and paired t over the conditions: the quantities the
rule of docs/MODEL.md compares (a default changes only by a mean gain larger than the mean
spread, behind on no condition by more than that condition's spread). Standard library only.
"""
import glob
import json
import os
import statistics
import sys


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    root, method = sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else "pyramid"
    runs_dir = os.path.join(root, "runs")
    if not os.path.isdir(runs_dir):
        sys.exit(f"seed_spread: {root} has no runs/ (not a results directory)")
    spec = json.load(open(os.path.join(root, "experiment.json")))["spec"]
    conditions = [c["label"] for c in spec["conditions"]]
    variants, rows = None, []
    for c in conditions:
        # A run's first model (model_seeds adds -seedII files): the run's own selection.
        files = sorted(glob.glob(os.path.join(runs_dir, c, f"{method}-run[0-9][0-9][0-9].json")))
        sel = [json.load(open(f)).get("selection") for f in files]
        sel = [s for s in sel if s and "inner_seed_accuracy" in s]
        if not sel:
            print(f"{c}: no runs with per-seed inner accuracies", file=sys.stderr)
            continue
        variants = sel[0]["variants"]
        means = [100 * statistics.mean(statistics.mean(s["inner_seed_accuracy"][v]) for s in sel)
                 for v in range(len(variants))]
        spreads = [100 * statistics.mean(max(s["inner_seed_accuracy"][v]) -
                                         min(s["inner_seed_accuracy"][v]) for s in sel)
                   for v in range(len(variants))]
        rows.append((c, len(sel), means, spreads))
    if not rows:
        sys.exit("seed_spread: nothing to summarise")
    print("| condition | runs | " + " | ".join(variants) + " |")
    print("|---|---|" + "---|" * len(variants))
    for c, n, means, spreads in rows:
        cells = [f"{m:.1f} ({s:.1f})" for m, s in zip(means, spreads)]
        print(f"| {c} | {n} | " + " | ".join(cells) + " |")
    mean_spread = statistics.mean(s for _, _, _, spreads in rows for s in spreads)
    print(f"\nmean spread over conditions and variants: {mean_spread:.2f}")
    for v in range(1, len(variants)):
        gains = [means[v] - means[0] for _, _, means, _ in rows]
        line = f"{variants[v]} against {variants[0]}: mean gain {statistics.mean(gains):+.2f}"
        if len(gains) > 1 and statistics.stdev(gains) > 0:
            sd = statistics.stdev(gains)
            line += f", sd {sd:.2f}, paired t {statistics.mean(gains) / (sd / len(gains) ** 0.5):.2f}"
        behind = [(c, g, statistics.mean(sp)) for (c, _, _, sp), g in zip(rows, gains)
                  if g < -statistics.mean(sp)]
        line += "; behind by more than its spread on " + (
            ", ".join(f"{c} ({g:+.1f} < -{s:.1f})" for c, g, s in behind) if behind else "none")
        print(line)


if __name__ == "__main__":
    main()
