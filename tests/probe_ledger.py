#!/usr/bin/env python3
"""experiments/probes/inner_paired.py's seed ledger, against a stand-in for inner_dtw.

    tests/probe_ledger.py

The stand-in prints two conditions' per-run inner accuracies as inner_dtw --runs yes does, a
variant (any --set) a point ahead on every seed, so that the probe's verdict is known. Checks
that --first-seed fresh takes the lowest block the ledger does not hold, that --record appends
the decision with its seeds and gains, that a worn block is run with a warning, that a damaged
ledger and --record with --only are refused by name, and that a failed fit leaves the ledger as
it was; and that the committed ledger reads. Standard library only; exits non-zero on a failure.
"""
import json
import os
import stat
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
PROBE = os.path.join(HERE, "..", "experiments", "probes", "inner_paired.py")
sys.path.insert(0, os.path.dirname(PROBE))
import inner_paired  # noqa: E402  (the committed ledger is read with the probe's own reader)

STAND_IN = r'''#!/usr/bin/env python3
import sys
args = sys.argv[1:]
seed = int(args[args.index("--seed") + 1])
variant = "--set" in args
if "fail=1" in args:
    sys.exit("stand-in: asked to fail")
for c, runs in (("cond-a", 3), ("cond-b", 1)):
    for r in range(runs):
        acc = 80 + r + 0.5 * (seed % 3) + (1.0 if variant else 0.0) + (0.25 * r * seed if variant else 0)
        print(f"{c} run {r}: inner DTW 1-NN 70.00 %, pyramid {acc:.2f} %")
'''

failures = []


def check(what, ok):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def probe(binary, ledger, *args):
    cmd = [sys.executable, PROBE, "--binary", binary, "--ledger", ledger, *args]
    return subprocess.run(cmd, capture_output=True, text=True)


with tempfile.TemporaryDirectory() as tmp:
    binary = os.path.join(tmp, "inner_dtw")
    with open(binary, "w") as f:
        f.write(STAND_IN)
    os.chmod(binary, os.stat(binary).st_mode | stat.S_IXUSR)
    ledger = os.path.join(tmp, "ledger.json")

    done = probe(binary, ledger, "--first-seed", "fresh", "--record", "--set", "a.b=1")
    check("a fresh probe on an empty ledger runs", done.returncode == 0)
    check("an empty ledger's fresh seeds are 0-2", "seeds 0-2 have judged no decision" in done.stderr)
    check("the variant a point ahead on every seed passes",
          "mean gain +1." in done.stdout and "passes the paired rule" in done.stdout)
    entries = json.load(open(ledger))["entries"]
    check("--record appends one entry", len(entries) == 1)
    check("the entry holds its seeds and sets",
          entries[0]["seeds"] == [0, 1, 2] and entries[0]["sets"] == ["a.b=1"])
    # cond-b, one run: its gain is the mean over seeds 0-2 of 1 + 0 = 1.
    check("the entry holds each condition's gain", entries[0]["gains"].get("cond-b") == 1.0)

    done = probe(binary, ledger, "--first-seed", "fresh", "--record", "--set", "a.b=2")
    check("the next fresh block is 3-5", done.returncode == 0 and "seeds 3-5" in done.stderr)
    check("a second decision is appended",
          [e["seeds"] for e in json.load(open(ledger))["entries"]] == [[0, 1, 2], [3, 4, 5]])

    done = probe(binary, ledger, "--first-seed", "fresh", "--seeds", "2", "--set", "a.b=3")
    check("two fresh seeds skip both blocks", "seeds 6-7 have judged no decision" in done.stderr)

    done = probe(binary, ledger, "--first-seed", "2", "--set", "a.b=3")
    check("a worn block runs with a warning naming its decisions",
          done.returncode == 0 and "seeds 2-4 have judged 2 decision(s)" in done.stderr)
    check("a probe without --record leaves the ledger",
          len(json.load(open(ledger))["entries"]) == 2)

    before = open(ledger).read()
    done = probe(binary, ledger, "--first-seed", "fresh", "--record", "--set", "fail=1")
    check("a failed fit exits non-zero", done.returncode != 0 and "failed" in done.stderr)
    check("a failed fit leaves the ledger as it was", open(ledger).read() == before)

    done = probe(binary, ledger, "--record", "--only", "cond-a", "--set", "a.b=1")
    check("--record with --only is refused", done.returncode != 0 and "--only" in done.stderr)

    done = probe(binary, ledger, "--first-seed", "soon", "--set", "a.b=1")
    check("a bad --first-seed is refused", done.returncode != 0 and "'soon'" in done.stderr)

    with open(ledger, "w") as f:
        f.write('{"entries": [{"seeds": [-1]}]}')
    done = probe(binary, ledger, "--first-seed", "fresh", "--set", "a.b=1")
    check("a damaged ledger is refused by name",
          done.returncode != 0 and ledger in done.stderr and "entry 0" in done.stderr)

committed = inner_paired.read_ledger(
    os.path.join(os.path.dirname(PROBE), "seed_ledger.json"))
check("the committed ledger reads and holds decisions", len(committed) > 0)
check("its fresh block is past the worn seeds 0-5",
      inner_paired.fresh_block(committed, 3) >= 6)

if failures:
    sys.exit(f"probe_ledger: {len(failures)} check(s) failed")
