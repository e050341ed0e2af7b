"""Start-up of the ``smartshapes`` command: this checkout against another one, in turn (issue 16, item 3).

Each command runs as a fresh ``python -m smartshapes ...`` process, A (this checkout's ``src``) and
B (``--baseline``'s ``src``) alternating, after one warm-up each; the CPU time of each finished
process (user + sys, from ``getrusage``) and its wall time are recorded, and the medians and the
median of the pairwise ratios A/B are printed. Also prints the CLI layer's own share of one
tool command: the command against ``python -c 'import <the tool's CLI module>'``.

    git worktree add /tmp/smartshapes-old <old commit>
    PYTHONPATH=src python bench/cli_startup.py --baseline /tmp/smartshapes-old --runs 7
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _run(src: Path, args: list[str], cwd: Path) -> tuple[float, float]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    r = subprocess.run([sys.executable, *args], env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args)} exited {r.returncode} with PYTHONPATH={src}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def pair(a: Path, b: Path, args: list[str], runs: int, cwd: Path, b_args: list[str] | None = None) -> dict:
    b_args = b_args or args
    _run(a, args, cwd), _run(b, b_args, cwd)  # warm-up (numba cache, file cache)
    A, B = [], []
    for _ in range(runs):
        A.append(_run(a, args, cwd))
        B.append(_run(b, b_args, cwd))
    med = statistics.median
    return {
        "a_wall": med(x[0] for x in A),
        "a_cpu": med(x[1] for x in A),
        "b_wall": med(x[0] for x in B),
        "b_cpu": med(x[1] for x in B),
        "ratio_cpu": med(x[1] / y[1] for x, y in zip(A, B)),
        "ratio_wall": med(x[0] / y[0] for x, y in zip(A, B)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="another smartshapes checkout (its src/ is used)")
    ap.add_argument("--runs", type=int, default=7)
    opts = ap.parse_args()
    new, old = HERE / "src", opts.baseline / "src"
    with tempfile.TemporaryDirectory() as d:
        cwd = Path(d)
        subprocess.run(
            [sys.executable, "-m", "smartshapes", "grammars", "new", "house", "--size", "1", "-o", str(cwd / "h.json")],
            env={**os.environ, "PYTHONPATH": str(new)},
            check=True,
            stdout=subprocess.DEVNULL,
        )
        commands = [
            ["--help"],
            ["--version"],
            ["info", "h.json"],
            *([tool, "--help"] for tool in ("parts", "worldbrush", "grammars", "waterfalls", "fluids")),
            ["grammars", "new", "house", "--size", "1", "-o", "out.json"],
        ]
        print(f"A = {new}\nB = {old}\nmedians of {opts.runs} runs each, A and B in turn; ratio = median of A/B pair by pair\n")
        print(f"{'command':<44} {'A cpu s':>8} {'B cpu s':>8} {'A/B cpu':>8} {'A wall s':>9} {'B wall s':>9} {'A/B wall':>9}")
        for args in commands:
            r = pair(new, old, ["-m", "smartshapes", *args], opts.runs, cwd)
            print(
                f"{'smartshapes ' + ' '.join(args):<44} {r['a_cpu']:8.3f} {r['b_cpu']:8.3f} {r['ratio_cpu']:8.3f} {r['a_wall']:9.3f} {r['b_wall']:9.3f} {r['ratio_wall']:9.3f}"
            )
        print("\nthe CLI layer's own share (A only): a tool command against importing that tool's CLI module alone")
        for tool in ("parts", "worldbrush", "grammars", "waterfalls", "fluids"):
            r = pair(new, new, ["-m", "smartshapes", tool, "--help"], opts.runs, cwd, b_args=["-c", f"import smartshapes.{tool}.cli"])
            print(
                f"{'smartshapes ' + tool + ' --help':<44} {r['a_cpu']:8.3f} {r['b_cpu']:8.3f} {r['ratio_cpu']:8.3f}   overhead {r['a_cpu'] - r['b_cpu']:+.3f} s cpu"
            )


if __name__ == "__main__":
    main()
