"""Runs the commands and code blocks of README.md and docs/*.md as written (issue 16: a doc that
drifts from the code fails the suite). Every line of a ```sh block is run by bash, in order, from a scratch working
directory laid out as a user's checkout is (build/ is this build, ../shared/datasets the data);
every ```python block by python3 from there. Long commands run quickly through the documented
variable HGG_QUICK=200 (train and experiment divide every epoch count by it; experiments run one seed
and two folds): the numbers mean nothing, the commands must simply work. Lines that set up a
machine or open a window, and the benchmarks (minutes of timing each, run by hand: PERFORMANCE.md
says what they measured), are not run; SKIPPED says which and why. Blocks of other languages
(```json examples with "..." in them, ``` diagrams) are data, not commands.

    tests/doc_commands.py SOURCE_DIR BUILD_DIR [DATASETS_DIR]   (default: $HGG_DATA, else
                                                            SOURCE_DIR/../shared/datasets)
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

SKIPPED = [
    (r"^scripts/run-(main|tests)\.sh", "the set-up commands themselves (CI runs run-tests.sh)"),
    (r"^xdg-open ", "opens a window"),
    (r"^python3 -m venv |^env/bin/pip ", "the python.pip_install test runs these"),
    (r"^scripts/build\.sh$", "the build itself (this suite runs on its result)"),
    (r"^build/bench/|^bench/", "a benchmark: minutes of timing, run by hand (PERFORMANCE.md)"),
]


def blocks(text):
    """(language, first line number, lines) of every fenced block."""
    out, lang, start, body = [], None, 0, []
    for number, line in enumerate(text.splitlines(), 1):
        fence = re.match(r"^```(\w*)\s*$", line)
        if fence and lang is None:
            lang, start, body = fence.group(1) or "text", number + 1, []
        elif line.startswith("```") and lang is not None:
            out.append((lang, start, body))
            lang = None
        elif lang is not None:
            body.append(line)
    return out


def shell_commands(lines, first):
    """Commands with their line numbers: continuation lines joined, comments and blanks left out."""
    out, pending, at = [], "", first
    for offset, line in enumerate(lines):
        if not pending:
            at = first + offset
        stripped = line.rstrip()
        if stripped.endswith("\\"):
            pending += stripped[:-1] + " "
            continue
        command = (pending + stripped).strip()
        pending = ""
        if command and not command.startswith("#"):
            out.append((at, command))
    return out


def main():
    source, build = (os.path.abspath(a) for a in sys.argv[1:3])
    datasets = os.path.abspath(sys.argv[3] if len(sys.argv) > 3 else os.environ.get(
        "HGG_DATA") or os.path.join(source, "..", "shared", "datasets"))
    if not os.path.isdir(os.path.join(datasets, "msr_action3d")):
        print(f"no datasets in {datasets}: the docs' commands need them")
        return 1 if os.environ.get("HGG_REQUIRE_DATA") == "1" else 77
    scratch = tempfile.mkdtemp(prefix="hgg-doc-")
    work = os.path.join(scratch, "checkout")
    os.makedirs(work)
    os.symlink(build, os.path.join(work, "build"))
    os.symlink(os.path.join(source, "experiments"), os.path.join(work, "experiments"))
    os.symlink(os.path.dirname(datasets), os.path.join(scratch, "shared"))
    env = dict(os.environ, HGG_QUICK="200", PYTHONPATH=os.path.join(build, "python"),
               HGG_EXAMPLE_QUICK="1")
    env.pop("HGG_DATA", None)  # the docs' default: ../shared/datasets
    if os.geteuid() == 0:  # CI runs as root, which Open MPI's mpirun refuses unless told
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    failures, ran = [], 0

    def run(argv, where, what):
        """Runs one command or block from the scratch checkout; a failure keeps its output."""
        nonlocal ran
        t0 = time.time()
        r = subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True)
        ran += 1
        status = "ok" if r.returncode == 0 else f"FAILED (exit {r.returncode})"
        print(f"{status:>6} {where} ({time.time() - t0:.1f} s): {what}")
        if r.returncode != 0:
            failures.append(f"{where}: {what}\n{r.stdout[-2000:]}{r.stderr[-2000:]}")

    docs = ["README.md"] + sorted(
        os.path.join("docs", name) for name in os.listdir(os.path.join(source, "docs"))
        if name.endswith(".md"))
    for doc in docs:
        for lang, first, lines in blocks(open(os.path.join(source, doc), encoding="utf-8").read()):
            if lang in ("sh", "bash"):
                for number, command in shell_commands(lines, first):
                    why = next((w for pattern, w in SKIPPED if re.search(pattern, command)), None)
                    if why:
                        print(f"SKIPPED {doc}:{number}: {command}  ({why})")
                        continue
                    run(["bash", "-c", command], f"{doc}:{number}", command)
            elif lang == "python":
                script = os.path.join(scratch, f"block-{os.path.basename(doc)}-{first}.py")
                with open(script, "w", encoding="utf-8") as f:
                    f.write("\n".join(lines) + "\n")
                run([sys.executable, script], f"{doc}:{first}", "python block")
    for f in failures:
        print("\n" + f)
    print(f"{ran} commands and blocks run, {len(failures)} failed")
    if failures:
        print(f"(their outputs are in {work})")
        return 1
    shutil.rmtree(scratch)
    return 0


if __name__ == "__main__":
    sys.exit(main())
