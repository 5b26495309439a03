#!/usr/bin/env python3
"""The screenings' paired rule on nested selection's inner folds, without the outer runs.

    experiments/probes/inner_paired.py [--binary build/bench/inner_dtw] [--seeds 3]
        [--first-seed K|fresh] [--ledger FILE] [--record] [--cache DIR] [--only LABEL]
        [--base SET ...] [--base-binary B [--check-base LABEL]] --set SET [--set SET ...]

Fits the pyramid on the inner folds of the six screening conditions (inner_dtw --pyramid yes
--runs yes: each run's training subjects dealt to five subject-grouped folds, as nested
selection deals them) with seeds 0 .. seeds-1 (inner_dtw --seed: the seeds of select.pyramid.seeds;
--first-seed K: K .. K+seeds-1, fresh draws of the seed for the defaults as for the variant, since
the defaults were chosen on seeds 0-2 and their inner accuracies there are the best of many),
once at the defaults (with the --base sets) and once with the --set ones added, and prints the
paired rule of experiments/probes/paired_gain.py over the runs' inner accuracies: g_c, the mean
over a condition's runs and seeds of the variant's gain in points, se_c over the runs' mean gains
(over the seeds for a condition of one run), the mean of the g_c and its standard error
sqrt(sum se_c^2) / conditions, and the conditions behind both significantly and materially
(paired_gain.paired_rule, the one copy of the rule).
The same folds and seeds as a pyramid-select* screening's inner accuracies, so a variant can be
looked at in minutes before a screening is written for it; a screening, with its outer runs,
is still what decides a default (docs/MODEL.md). No test subject is loaded into a fit or scored.
--cache keeps each (probe binary, sets, seed)'s output, so that the defaults are fitted once;
--base-binary fits (or finds in the cache) the defaults with another build of the probe, one
whose defaults are the same models (a change that adds a parameter; check it on one condition
with --only first), so that a new parameter's variants need not refit them; --check-base LABEL
makes that check first (seed 0, condition LABEL: both builds' defaults, with the --base sets,
must give the same inner accuracy on every run, or the probe stops).

The seed ledger (--ledger, default seed_ledger.json beside this script) lists the decisions each
block of seeds has judged. A block that has judged a decision is worn for the next one: the
defaults that survived it are, on those seeds, the best of several draws, and a variant meets
them at a disadvantage (docs/MODEL.md, "The probes' seeds are worn"). --first-seed fresh takes
the lowest block of --seeds seeds none of which the ledger holds; any other block is run as
asked, with a warning that says how many decisions it has judged. --record appends this probe's
decision to the ledger (the seeds, the sets, every condition's gain and the verdict; not with
--only, which decides nothing). Standard library only.
"""
import argparse
import datetime
import hashlib
import json
import os
import re
import statistics
import subprocess
import sys

from paired_gain import paired_rule  # the screenings' rule, one copy of it

RUN = re.compile(r"^(\S+) run (\d+): inner DTW 1-NN [\d.]+ %, pyramid ([\d.]+) %$")


def inner(binary, sets, seed, cache, only):
    with open(binary, "rb") as f:  # another build of the probe is another cache entry
        build = hashlib.sha256(f.read()).hexdigest()
    key = hashlib.sha256(repr((build, sorted(sets), seed, only)).encode()).hexdigest()[:16]
    path = os.path.join(cache, f"{key}.txt") if cache else None
    if path and os.path.exists(path):
        text = open(path).read()
    else:
        cmd = [binary, "--pyramid", "yes", "--runs", "yes", "--seed", str(seed)]
        if only:
            cmd += ["--only", only]
        for s in sets:
            cmd += ["--set", s]
        print("running", " ".join(cmd), file=sys.stderr, flush=True)
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"inner_paired: {' '.join(cmd)} failed:\n{done.stderr}")
        text = done.stdout
        if path:
            os.makedirs(cache, exist_ok=True)
            with open(path + ".tmp", "w") as f:
                f.write(text)
            os.replace(path + ".tmp", path)
    acc = {}  # condition: {run: accuracy %}
    for line in text.splitlines():
        m = RUN.match(line)
        if m:
            acc.setdefault(m.group(1), {})[int(m.group(2))] = float(m.group(3))
    if not acc:
        sys.exit(f"inner_paired: no per-run accuracies in inner_dtw's output ({path or 'not kept'})")
    return acc


def read_ledger(path):
    """The ledger's entries, [] when the file does not exist yet; a damaged file stops the probe."""
    if not os.path.exists(path):
        return []
    try:
        with open(path) as f:
            entries = json.load(f)["entries"]
        for i, e in enumerate(entries):
            seeds = e["seeds"]
            if not seeds or not all(isinstance(k, int) and k >= 0 for k in seeds):
                raise ValueError(f"entry {i}: seeds must be a list of seeds >= 0")
    except (OSError, ValueError, KeyError, TypeError) as err:
        sys.exit(f"inner_paired: {path}: not a seed ledger ({err})")
    return entries


def fresh_block(entries, count):
    """The lowest first seed K such that none of K .. K+count-1 has judged a decision."""
    worn = {k for e in entries for k in e["seeds"]}
    k = 0
    while any(s in worn for s in range(k, k + count)):
        k += 1
    return k


def decisions_on(entries, seeds):
    """The entries that judged a decision on any of these seeds."""
    return [e for e in entries if set(e["seeds"]) & set(seeds)]


def append_entry(path, entries, entry):
    """Writes the ledger with one more entry, whole or not at all."""
    with open(path + ".tmp", "w") as f:
        json.dump({"entries": entries + [entry]}, f, indent=1, ensure_ascii=False)
        f.write("\n")
    os.replace(path + ".tmp", path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 epilog="The whole story: this script's docstring, and "
                                        "docs/EXPERIMENTS.md (\"Fresh seeds\").")
    ap.add_argument("--binary", default="build/bench/inner_dtw",
                    help="the inner_dtw build that fits the variant (default: %(default)s)")
    ap.add_argument("--seeds", type=int, default=3,
                    help="inner seeds per fold and side (default: %(default)s)")
    ap.add_argument("--first-seed", default="0", metavar="K|fresh",
                    help="the block's first seed, or fresh: the lowest block no decision in the "
                         "ledger has used (default: %(default)s)")
    ap.add_argument("--ledger", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                     "seed_ledger.json"),
                    help="the seed ledger (default: seed_ledger.json beside this script)")
    ap.add_argument("--record", action="store_true",
                    help="append this decision to the ledger (not with --only)")
    ap.add_argument("--cache", default="", metavar="DIR",
                    help="keep each fit's output here, so that the defaults are fitted once")
    ap.add_argument("--only", default="", metavar="LABEL",
                    help="one condition alone (a look, not a decision)")
    ap.add_argument("--base", action="append", default=[], metavar="SET",
                    help="a section.key=value both sides get (repeatable)")
    ap.add_argument("--base-binary", default="", metavar="B",
                    help="another inner_dtw build, whose defaults are the same models, for the "
                         "defaults' side")
    ap.add_argument("--check-base", default="", metavar="LABEL",
                    help="first check on condition LABEL, seed 0, that both builds' defaults "
                         "are the same models")
    ap.add_argument("--set", dest="sets", action="append", default=[], required=True,
                    metavar="SET", help="a section.key=value of the variant (repeatable)")
    a = ap.parse_args()
    if a.seeds < 1:
        sys.exit("inner_paired: --seeds must be at least 1")
    entries = read_ledger(a.ledger)
    if a.first_seed == "fresh":
        a.first_seed = fresh_block(entries, a.seeds)
        print(f"inner_paired: seeds {a.first_seed}-{a.first_seed + a.seeds - 1} have judged no "
              f"decision ({a.ledger})", file=sys.stderr)
    else:
        try:
            a.first_seed = int(a.first_seed)
        except ValueError:
            sys.exit(f"inner_paired: --first-seed must be a seed or fresh, not {a.first_seed!r}")
        if a.first_seed < 0:
            sys.exit("inner_paired: --first-seed must be at least 0")
    if a.record and a.only:
        sys.exit("inner_paired: --record with --only: one condition decides nothing")
    if a.check_base:
        if not a.base_binary:
            sys.exit("inner_paired: --check-base compares --binary's defaults with --base-binary's: "
                     "give --base-binary")
        want = inner(a.base_binary, a.base, 0, a.cache, a.check_base)
        got = inner(a.binary, a.base, 0, a.cache, a.check_base)
        if got != want:
            sys.exit(f"inner_paired: {a.binary}'s defaults are not {a.base_binary}'s models on "
                     f"{a.check_base} (seed 0: {got} against {want}); fit the defaults with "
                     f"--binary itself (no --base-binary)")
        print(f"inner_paired: {a.binary}'s defaults fit {a.check_base} as {a.base_binary}'s do "
              f"(seed 0: {want})", file=sys.stderr)
    seeds = range(a.first_seed, a.first_seed + a.seeds)
    worn = decisions_on(entries, seeds)
    if worn:
        print(f"inner_paired: warning: seeds {seeds[0]}-{seeds[-1]} have judged {len(worn)} "
              f"decision(s) already ({a.ledger}; --first-seed fresh draws unworn ones)",
              file=sys.stderr)
    base = [inner(a.base_binary or a.binary, a.base, k, a.cache, a.only) for k in seeds]
    var = [inner(a.binary, a.base + a.sets, k, a.cache, a.only) for k in seeds]
    print(f"{' '.join(a.sets)} against the defaults{' with ' + ' '.join(a.base) if a.base else ''}"
          f", {a.seeds} seeds" + (f" from {a.first_seed}" if a.first_seed else "") + ":")
    conditions, baseline = [], {}
    for c in base[0]:
        runs = sorted(base[0][c])
        conditions.append((c, [[var[k][c][r] - base[k][c][r] for k in range(a.seeds)]
                               for r in runs]))
        baseline[c] = statistics.mean(base[k][c][r] for k in range(a.seeds) for r in runs)
    verdict = paired_rule(conditions, baseline)
    print(f"  {verdict} (on the inner folds alone)")
    if a.record:
        # Read again: another probe may have recorded a decision while this one ran.
        append_entry(a.ledger, read_ledger(a.ledger), {
            "date": datetime.date.today().isoformat(),
            "seeds": list(seeds),
            "sets": a.sets,
            "base": a.base,
            "binary": a.binary,
            "gains": {c: round(statistics.mean(statistics.mean(x) for x in d), 2) + 0.0
                      for c, d in conditions},
            "verdict": verdict,
        })
        print(f"inner_paired: recorded in {a.ledger}", file=sys.stderr)

if __name__ == "__main__":
    main()
