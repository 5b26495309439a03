#!/usr/bin/env python3
"""The paired screening rule's numbers from a nested-selection results directory.

    experiments/probes/paired_gain.py DIR [METHOD]

DIR is `hgg experiment NAME -o DIR` (or docs/runs/NAME) of an experiment whose `select` ran each
variant over several seeds per inner fold (`select.METHOD.seeds`). Against the first variant,
for each other variant and condition: g_c, the mean over the condition's runs and seeds of the
paired difference of inner accuracy in points (same run, same seed), and se_c, its standard
error: over the runs' mean differences (a run's seeds share its data), or over the seeds when
the condition has one run; then the mean of the g_c, its standard error sqrt(sum se_c^2) /
conditions, their ratio, and the conditions behind both significantly and materially (g_c <
-2 se_c and g_c < -1 point). The rule of experiments/pyramid-select-side.json: adopted if the
mean is positive and more than twice its standard error, with no condition so behind.
Standard library only.
"""
import glob
import json
import math
import os
import statistics
import sys


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    root, method = sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else "pyramid"
    runs_dir = os.path.join(root, "runs")
    if not os.path.isdir(runs_dir):
        sys.exit(f"paired_gain: {root} has no runs/ (not a results directory)")
    spec = json.load(open(os.path.join(root, "experiment.json")))["spec"]
    per_condition = []  # (label, variants, [per-run per-variant seed lists])
    for c in (c["label"] for c in spec["conditions"]):
        # A run's first model (model_seeds adds -seedII files): the run's own selection.
        files = sorted(glob.glob(os.path.join(runs_dir, c, f"{method}-run[0-9][0-9][0-9].json")))
        sel = [json.load(open(f)).get("selection") for f in files]
        sel = [s for s in sel if s and "inner_seed_accuracy" in s]
        if not sel:
            print(f"{c}: no runs with per-seed inner accuracies", file=sys.stderr)
            continue
        per_condition.append((c, sel[0]["variants"], [s["inner_seed_accuracy"] for s in sel]))
    if not per_condition:
        sys.exit("paired_gain: nothing to summarise")
    variants = per_condition[0][1]
    for v in range(1, len(variants)):
        print(f"{variants[v]} against {variants[0]}:")
        verdict = paired_rule(
            [(c, [[100 * (a - b) for a, b in zip(r[v], r[0])] for r in runs])
             for c, _, runs in per_condition])
        print(f"  {verdict}")


def paired_rule(conditions, baseline=None):
    """Prints each condition's g_c and se_c and returns the rule's verdict as one line.

    conditions: (label, d) pairs, d[run][seed] the paired difference in points; baseline, when
    given, maps a label to the defaults' mean accuracy, printed beside its gain."""
    gains, errors, worse = [], [], []
    for c, d in conditions:
        # A run's seeds share its data: the pairs cluster by run, so the error is taken
        # over the runs' mean differences, and over the seeds only when there is one run.
        units = [statistics.mean(x) for x in d] if len(d) > 1 else d[0]
        g = statistics.mean(units)
        se = statistics.stdev(units) / math.sqrt(len(units)) if len(units) > 1 else 0.0
        gains.append(g)
        errors.append(se)
        if g < -2 * se and g < -1:
            worse.append(c)
        what = "runs" if len(d) > 1 else "seeds of its one run"
        base = f"defaults {baseline[c]:.2f}, " if baseline else ""
        print(f"  {c}: {base}g {g:+.2f}, se {se:.2f} over {len(units)} {what}")
    mean = statistics.mean(gains)
    se = math.sqrt(sum(e * e for e in errors)) / len(errors)
    ratio = mean / se if se > 0 else math.inf if mean > 0 else 0.0
    adopted = mean > 0 and ratio > 2 and not worse
    return (f"mean gain {mean:+.2f}, its standard error {se:.2f}, ratio {ratio:.2f}; "
            f"behind significantly and materially on {', '.join(worse) if worse else 'none'}: "
            f"{'passes' if adopted else 'does not pass'} the paired rule")

if __name__ == "__main__":
    main()
