#!/usr/bin/env python3
"""One method's test accuracy in two results directories, run by run.

    experiments/probes/compare_runs.py DIR_A DIR_B [METHOD]

DIR_A and DIR_B are `hgg experiment NAME -o DIR` directories (or docs/runs/NAME, or a copy of
one taken from an earlier commit, for example with `git archive COMMIT docs/runs/honest | tar -x
-C /tmp/old`) of the same experiment; METHOD defaults to pyramid. For every condition both hold:
the runs both have, B minus A in points run by run (a run of several model seeds at their mean), their mean and standard error, and the runs
where B is ahead, level and behind. Standard library only.
"""
import glob
import json
import math
import os
import statistics
import sys


def accuracies(root, method):
    """Condition -> run -> test accuracy in points; a run of several model seeds (model_seeds:
    its -seedII files beside it) at its models' mean, as the report takes it."""
    found = {}
    for path in glob.glob(os.path.join(root, "runs", "*", f"{method}-run*.json")):
        with open(path) as f:
            run = json.load(f)
        models = found.setdefault(run["condition"], {}).setdefault(run["run"], [])
        models.append(100 * run["test"]["accuracy"])
    return {c: {r: statistics.mean(v) for r, v in runs.items()} for c, runs in found.items()}


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    method = sys.argv[3] if len(sys.argv) == 4 else "pyramid"
    a, b = accuracies(sys.argv[1], method), accuracies(sys.argv[2], method)
    if not a or not b:
        sys.exit(f"compare_runs: no {method} run files in {sys.argv[1] if not a else sys.argv[2]}")
    for condition in sorted(set(a) & set(b)):
        runs = sorted(set(a[condition]) & set(b[condition]))
        d = [b[condition][r] - a[condition][r] for r in runs]
        se = statistics.stdev(d) / math.sqrt(len(d)) if len(d) > 1 else float("nan")
        print(f"{condition}: B - A {statistics.mean(d):+.2f} ± {se:.2f} over {len(d)} runs "
              f"(B ahead on {sum(x > 0 for x in d)}, level on {sum(x == 0 for x in d)}, "
              f"behind on {sum(x < 0 for x in d)}): "
              + " ".join(f"{x:+.2f}" for x in d))


if __name__ == "__main__":
    main()
