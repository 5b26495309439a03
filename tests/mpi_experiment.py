#!/usr/bin/env python3
"""hgg experiment under mpirun, on the real data (the smoke experiment, Florence3D, made
slower: see slow_smoke):

1. three ranks (`mpirun --oversubscribe -np 3`) write the run files, models and splits that one
   process writes, file for file (the runs' timings aside), and rank 0 the report;
2. a rank killed mid-run stops the run without a report and without a partial file, and a
   plain `--resume` completes it to what one process writes.

Usage: mpi_experiment.py HGG MPIRUN. Exit status 77 (skipped) when the datasets are missing,
unless HGG_REQUIRE_DATA is set.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SOURCE = Path(__file__).resolve().parent.parent
SEEDS = 4
JOBS = 4 * (SEEDS + 2)  # 4 methods over SEEDS rand25 runs and 2 loso folds


def slow_smoke(directory):
    """The smoke experiment with more runs and a larger SOM: its jobs take tens of milliseconds,
    and mpirun takes about a second to notice a killed rank and end the others, long enough for
    them to finish every job left, so that a kill would test nothing (it did, on a quiet
    machine). Here the jobs left after the first outlast that second. Returns the file."""
    experiment = json.loads((SOURCE / "experiments" / "smoke.json").read_text())
    experiment["name"] = "mpi-smoke"
    experiment["seeds"] = SEEDS
    experiment["set"]["som"] = ["layer1_som.epochs=100", "layer2_som.epochs=150",
                                "layer1_som.rows=16", "layer1_som.cols=16",
                                "layer2_som.rows=10", "layer2_som.cols=10", "labeller.epochs=30"]
    path = directory / "mpi-smoke.json"
    path.write_text(json.dumps(experiment))
    return path


def data_root():
    root = Path(os.environ.get("HGG_DATA") or SOURCE.parent / "shared" / "datasets")
    if not (root / "florence3d").is_dir():
        if os.environ.get("HGG_REQUIRE_DATA"):
            sys.exit(f"mpi_experiment: no Florence3D under {root}, and HGG_REQUIRE_DATA is set")
        print(f"mpi_experiment: skipped: no Florence3D under {root}")
        sys.exit(77)
    return root


def outputs(directory):
    """Every run file (without its timings), model and split, by path."""
    found = {}
    for sub in ("runs", "models", "splits"):
        for path in sorted((directory / sub).rglob("*")):
            if not path.is_file():
                continue
            key = str(path.relative_to(directory))
            if sub == "runs":
                run = json.loads(path.read_text())
                run.pop("seconds")
                found[key] = run
            else:
                found[key] = path.read_bytes()
    return found


def check(condition, message):
    if not condition:
        sys.exit(f"mpi_experiment: FAILED: {message}")


def main():
    hgg, mpirun = sys.argv[1], sys.argv[2]
    data = data_root()
    env = dict(os.environ)
    if os.geteuid() == 0:  # CI runs as root, which Open MPI refuses unless told
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    env.pop("HGG_QUICK", None)
    launch = [mpirun, "--oversubscribe", "-np", "3"]
    with tempfile.TemporaryDirectory(prefix="hgg-mpi-") as tmp:
        tmp = Path(tmp)
        experiment = [hgg, "experiment", str(slow_smoke(tmp)), "--data", str(data), "-q"]
        subprocess.run(experiment + ["-o", str(tmp / "serial")], env=env, check=True)
        serial = outputs(tmp / "serial")
        check(sum(k.startswith("runs") for k in serial) == JOBS, f"{JOBS} serial runs")

        # 1. Three ranks share the jobs.
        subprocess.run(launch + experiment + ["-o", str(tmp / "mpi")], env=env, check=True)
        check(outputs(tmp / "mpi") == serial, "three ranks wrote what one process writes")
        timing = json.loads((tmp / "mpi" / "timing.json").read_text())
        check(timing["processes"] == 3, f"timing.json says 3 processes: {timing}")
        check((tmp / "mpi" / "report.html").is_file(), "rank 0 wrote the report")
        print("mpi_experiment: 3 ranks = 1 process, file for file")

        # 2. Rank 1 killed once the first job has finished.
        killed_dir = tmp / "killed"
        run = subprocess.Popen(launch + experiment + ["-o", str(killed_dir)], env=env,
                               stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while not list((killed_dir / "runs").rglob("*.json")):
            check(run.poll() is None, "the run ended before any job finished")
            check(time.monotonic() < deadline, "no job finished in 120 s")
            time.sleep(0.01)
        victim = None
        for child in subprocess.run(["pgrep", "-P", str(run.pid)], capture_output=True,
                                    text=True).stdout.split():
            try:
                environ = Path(f"/proc/{child}/environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"OMPI_COMM_WORLD_RANK=1" in environ:
                victim = int(child)
        check(victim is not None, "found rank 1 among mpirun's children")
        os.kill(victim, signal.SIGKILL)
        _, err = run.communicate(timeout=120)
        check(run.returncode != 0, "mpirun failed once a rank was killed")
        left = [k for k in outputs(killed_dir) if k.startswith("runs")]
        check(len(left) < JOBS, f"the kill left jobs unfinished ({len(left)} of {JOBS} ran)")
        check(not (killed_dir / "timing.json").exists(), "no timing.json after a killed rank")
        check(not list(killed_dir.rglob("*.tmp*")), "no partial file left behind")
        print(f"mpi_experiment: rank 1 killed with {len(left)} of {JOBS} jobs done")
        subprocess.run(experiment + ["-o", str(killed_dir), "--resume"], env=env, check=True)
        check(outputs(killed_dir) == serial, "--resume completed the killed run")
        check((killed_dir / "timing.json").is_file(), "--resume finished the experiment")
        print("mpi_experiment: --resume completed it, file for file")


if __name__ == "__main__":
    main()
