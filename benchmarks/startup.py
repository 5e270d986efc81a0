"""Start-up: whole processes that import ggik, load the shipped model and solve one goal.

    python benchmarks/startup.py [--before DIR] [--runs 5] [--threads 1]

Times, each as a fresh process (wall clock, and the child's user + system CPU time from the
operating system's accounting), these commands:

* ``import``: ``python -c "import ggik"``;
* ``pretrained``: ``python -c "import ggik; ggik.IKSolver.pretrained()"``;
* ``ggik-solve``: ``python -m ggik.solve robot=panda pose=[0.4,0.1,0.5,0,1,0,0] refine=true k=5``
  (into a temporary Hydra run directory).

They run from this checkout and, with ``--before DIR``, from another checkout of ggik (e.g. a
``git worktree add DIR <commit>``), in alternation (A B A B ...) after one warm-up run each,
with the same Python; the table gives the medians and the median of the pairwise ratios
A / B, and ``pretrained`` against ``import`` in each tree. On a shared machine compare the
ratios, not the seconds.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
COMMANDS = {
    "import": ["-c", "import ggik"],
    "pretrained": ["-c", "import ggik; ggik.IKSolver.pretrained()"],
    "ggik-solve": ["-m", "ggik.solve", "robot=panda", "pose=[0.4,0.1,0.5,0,1,0,0]",
                   "refine=true", "k=5"],
}  # fmt: skip


def run_once(tree: Path, args: list[str], env: dict, run_dir: str) -> tuple[float, float]:
    """(wall s, CPU s) of one process run from ``tree`` (its ggik comes first on the path)."""
    if args[0] == "-m" and args[1] == "ggik.solve":
        args = args + [f"hydra.run.dir={run_dir}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True,
                         text=True)  # fmt: skip
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed in {tree}:\n{out.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--before", type=Path, help="another ggik checkout to compare with")
    parser.add_argument("--runs", type=int, default=5, help="counted runs of each command")
    parser.add_argument("--threads", type=int, default=1, help="OMP_NUM_THREADS of the runs")
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), choices=list(COMMANDS))
    args = parser.parse_args(argv)
    trees = {"A": HERE}
    if args.before is not None:
        if not (args.before / "ggik" / "__init__.py").is_file():
            raise SystemExit(f"--before {args.before}: not a ggik checkout (no ggik/__init__.py)")
        trees["B"] = args.before.resolve()
    env = dict(os.environ, OMP_NUM_THREADS=str(args.threads), PYTHONPATH="")
    times: dict[tuple[str, str], list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.commands:
            for i in range(args.runs + 1):  # the first of each is the warm-up
                for label, tree in trees.items():
                    t = run_once(tree, COMMANDS[name], env, f"{tmp}/{label}{i}")
                    if i:
                        times.setdefault((label, name), []).append(t)
    where = " | ".join(f"{label} = {tree}" for label, tree in trees.items())
    print(f"# benchmarks/startup.py | {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs | python {platform.python_version()} | "
          f"OMP_NUM_THREADS={args.threads} | {args.runs} runs each after a warm-up, in "
          f"alternation | {where}")  # fmt: skip
    print()
    head = "| command | tree | wall s (median) | CPU s (median) |"
    if "B" in trees:
        head += " A / B wall | A / B CPU |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for name in args.commands:
        for label in trees:
            ts = times[(label, name)]
            row = (f"| {name} | {label} | {statistics.median(t[0] for t in ts):.2f} | "
                   f"{statistics.median(t[1] for t in ts):.2f} |")  # fmt: skip
            if "B" in trees:
                if label == "A":
                    pairs = list(zip(ts, times[("B", name)], strict=True))
                    wall = statistics.median(a[0] / b[0] for a, b in pairs)
                    cpu = statistics.median(a[1] / b[1] for a, b in pairs)
                    row += f" {wall:.2f} | {cpu:.2f} |"
                else:
                    row += " | |"
            print(row)
    if "pretrained" in args.commands and "import" in args.commands:
        print()
        for label in trees:
            pairs = zip(times[(label, "pretrained")], times[(label, "import")], strict=True)
            ratio = statistics.median(p[0] / i[0] for p, i in pairs)
            print(f"{label}: pretrained / import (wall, median of the run-by-run ratios): "
                  f"{ratio:.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
