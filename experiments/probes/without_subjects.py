#!/usr/bin/env python3
"""The pyramid fitted with and without its training sequences' subjects, on the honest conditions.

A researcher's own data often comes without subjects (hgg.fit_arrays and ActionClassifier.fit
take them as an option), and the pyramid makes its choices (the read-out's C, the cut, the
trajectory layer's weight) on folds grouped by subject. This prints each condition's test
accuracy for one model a run (seed 0) fitted with the subjects and fitted without them, so that
what the fallback costs is measured. It chooses nothing: no default is set by it.

    PYTHONPATH=build/python python3 experiments/probes/without_subjects.py [--only LABEL ...]

Run with an older build's module (PYTHONPATH=that build's python/) to measure its fallback.
Conditions: MSRAction3D cs (AS1, AS2, AS3, the 20 classes of cvpr12), its cs-all over the first
ten folds of make_split(seed 0), Florence3D and UTKinect leave one subject out.
"""
import argparse
import sys
import time

import hgg

CONDITIONS = [
    ("msr-as1-cs", "msr", "AS1", "cs", None),
    ("msr-as2-cs", "msr", "AS2", "cs", None),
    ("msr-as3-cs", "msr", "AS3", "cs", None),
    ("msr-all-cs", "msr", "cvpr12", "cs", None),
    ("msr-all-cs-all", "msr", "cvpr12", "cs-all", 10),
    ("florence-loso", "florence", "all", "loso", None),
    ("utkinect-loso", "utkinect", "all", "loso", None),
]


def accuracy(model, test):
    return sum(model.predict(s.frames).label == s.label for s in test) / len(test)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help="condition labels to run")
    args = ap.parse_args()
    print("condition | runs | with subjects % | without % | difference")
    print("---|---|---|---|---")
    for label, name, subset, protocol, folds in CONDITIONS:
        if args.only and label not in args.only:
            continue
        data = hgg.load_dataset(name, subset=subset)
        topology = hgg.builtin_topology(name)
        split = hgg.make_split(data, protocol).folds
        split = split[:folds] if folds else split
        with_s, without_s = [], []
        t0 = time.time()
        for fold in split:
            train_ids, test_ids = set(fold.train), set(fold.test)
            train = [s for s in data.sequences if s.id in train_ids]
            test = [s for s in data.sequences if s.id in test_ids]
            arrays = [s.frames for s in train]
            labels = [s.label for s in train]
            for subjects, out in (([s.subject for s in train], with_s), (None, without_s)):
                model, _ = hgg.fit_arrays(arrays, labels, data.class_names, topology,
                                          seed=0, subjects=subjects)
                out.append(100 * accuracy(model, test))
        a, b = sum(with_s) / len(with_s), sum(without_s) / len(without_s)
        print(f"{label} | {len(split)} | {a:.2f} | {b:.2f} | {b - a:+.2f}", flush=True)
        print(f"  ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
