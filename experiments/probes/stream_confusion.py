#!/usr/bin/env python3
"""Frame by frame, what a stream experiment's methods decided against the truth.

    experiments/probes/stream_confusion.py DIR [CONDITION]

DIR is `hgg experiment NAME -o DIR` (or docs/runs/NAME) of a stream experiment (protocol
stream-loso, such as utkinect-stream); CONDITION its condition label (default
utkinect-stream). For each method, over every run and recording: the frames of each true class
(none included: the frames in no true action) and how its closed segments painted them, as a
confusion matrix (rows the truth, columns the decision), then per class the frames right; and
the totals of action frames decided none and of none frames decided as an action; last, the
recogniser (pyramid) against each other method, fold by fold: the mean paired difference of
closed-segment frame accuracy and of F1@50, its standard error over the folds, and the folds
where the recogniser is ahead. The segments
are those the run files keep (`stream.recordings`: `truth` and `segments`, [start, end, label]
inclusive, label -1 none). Standard library only.
"""
import glob
import json
import math
import os
import statistics
import sys


def painted(segments, frames):
    labels = [-1] * frames
    for start, end, label in segments:
        for t in range(start, min(end, frames - 1) + 1):
            labels[t] = label
    return labels


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    root = sys.argv[1]
    condition = sys.argv[2] if len(sys.argv) == 3 else "utkinect-stream"
    directory = os.path.join(root, "runs", condition)
    files = sorted(glob.glob(os.path.join(directory, "*-run*.json")))
    if not files:
        sys.exit(f"stream_confusion: no run files in {directory}")
    by_method = {}
    for path in files:
        with open(path) as f:
            run = json.load(f)
        if "stream" not in run:
            sys.exit(f"stream_confusion: {path} is not a stream run (no 'stream' key)")
        by_method.setdefault(run["method"], []).append(run)
    for method, runs in by_method.items():
        names = runs[0]["class_names"]
        if names and names[-1] == "none":
            names = names[:-1]  # the model's class none is the decision -1 here
        k = len(names) + 1  # index 0: none
        confusion = [[0] * k for _ in range(k)]
        for run in runs:
            for rec in run["stream"]["recordings"]:
                n = rec["frames"]
                truth = painted(rec["truth"], n)
                decided = painted(rec["segments"], n)
                for t, d in zip(truth, decided):
                    confusion[t + 1][d + 1] += 1
        labels = ["none"] + names
        print(f"== {condition}: {method}, {len(runs)} runs (rows: truth, columns: closed segments)")
        width = max(len(x) for x in labels)
        print(" " * width + " " + " ".join(f"{x[:6]:>6}" for x in labels))
        for i, row in enumerate(confusion):
            print(f"{labels[i]:>{width}} " + " ".join(f"{v:>6}" for v in row))
        for i, row in enumerate(confusion):
            total = sum(row)
            if total:
                print(f"  {labels[i]}: {row[i]} of {total} frames right ({100 * row[i] / total:.1f} %)")
        action_as_none = sum(confusion[i][0] for i in range(1, k))
        action_frames = sum(sum(confusion[i]) for i in range(1, k))
        none_as_action = sum(confusion[0][1:])
        print(f"  action frames decided none: {action_as_none} of {action_frames}; "
              f"none frames decided as an action: {none_as_action} of {sum(confusion[0])}")

    paired(condition, by_method)


def paired(condition, by_method):
    if "pyramid" not in by_method:
        return
    own = {run["run"]: run["stream"] for run in by_method["pyramid"]}
    for method, runs in by_method.items():
        if method == "pyramid":
            continue
        other = {run["run"]: run["stream"] for run in runs}
        common = sorted(set(own) & set(other))
        if len(common) < 2:
            continue
        for key, name, scale in (("segment_frame_accuracy", "closed-segment frames", 100),
                                 ("f1_50", "F1@50", 1)):
            def value(stream):
                v = stream[key]
                return (v["f1"] if isinstance(v, dict) else v) * scale
            d = [value(own[r]) - value(other[r]) for r in common]
            se = statistics.stdev(d) / math.sqrt(len(d))
            print(f"== {condition}: pyramid - {method}, {name}: {statistics.mean(d):+.2f} "
                  f"± {se:.2f} (paired, {len(d)} folds; ahead on {sum(x > 0 for x in d)})")


if __name__ == "__main__":
    main()
