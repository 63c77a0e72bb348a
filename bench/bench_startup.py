"""Benchmark: the start-up of every command, as ``python -m testbed.X --help`` (whole process).

Run: ``python bench/bench_startup.py [--repeat 3]``. Each command is started as a new Python
process with this interpreter, best of ``--repeat``; the target is under 0.5 s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

COMMANDS = ("map", "evaluate", "report", "render", "benchmark", "generate", "train")


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    print("| command | `--help` wall [s] |")
    print("| --- | --- |")
    for name in COMMANDS:
        best = float("inf")
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", f"testbed.{name}", "--help"], check=True,
                           capture_output=True)
            best = min(best, time.perf_counter() - t0)
        print(f"| `python -m testbed.{name} --help` | {best:.2f} |")


if __name__ == "__main__":
    main()
