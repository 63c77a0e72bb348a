"""Run every benchmark of BENCHMARKS.md, one after the other, and print their tables.

Run: ``python bench/run_all.py [--quick] [--only NAME ...] [--out bench.md]``, and
``--write BENCHMARKS.md --run NAME=DIR ...`` to regenerate that file's many-map tables from
the benchmark runs' ``benchmark.json`` (`bench/tables.py`; ``--tables-only`` runs nothing
else). Each benchmark
runs in its own process (so that one's caches and threads do not touch the next), with the
machine and the versions printed first, as every table of BENCHMARKS.md states them.
``--quick`` runs the short variants (for a smoke test; the tables of BENCHMARKS.md use the
defaults). The whole default run takes about 20 minutes on the 2-vCPU machine of
BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# name -> (script, default arguments, quick arguments)
BENCHMARKS = {
    "traversability": ("bench_traversability.py", [], ["--size", "501", "--repeat", "2"]),
    "episode": ("bench_episode.py", ["--batch", "1", "16", "64"], ["--batch", "1", "--repeat",
                                                                   "1"]),
    "sensing": ("bench_sensing.py", [], ["--batch", "1", "16", "--seconds", "0.3"]),
    "fis": ("bench_fis.py", [], ["--seconds", "0.2", "--skfuzzy-rows", "20"]),
    "training": ("bench_training.py", ["--generations", "2"], ["--generations", "0",
                                                               "--population", "8"]),
    "generation": ("bench_generation.py", [], ["--genomes", "5"]),
    "executors": ("bench_executors.py", [], ["--generations", "0"]),
    "startup": ("bench_startup.py", [], ["--repeat", "1"]),
    "planner": ("bench_planner.py", [], ["--maps", "1", "--size", "30"]),
    "scaling": ("bench_scaling.py", [], ["--robots", "4", "8", "--maps", "100",
                                         "--dem-cells", "0", "--seconds", "2"]),
    "env": ("bench_env.py", [], ["--repeat", "1"]),
}


def machine() -> str:
    """One line on the machine and the versions that decide the numbers."""
    sys.path.insert(0, str(HERE.parent / "src"))
    from testbed._repo import cpu_model, package_versions

    versions = ", ".join(f"{k} {v}" for k, v in package_versions().items())
    return f"{cpu_model()}, {platform.system()} {platform.release()}; {versions}"


def main() -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="the short variants (a smoke test)")
    p.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), default=None)
    p.add_argument("--out", type=Path, default=None, help="also write everything here")
    p.add_argument("--write", type=Path, default=None, metavar="BENCHMARKS.md",
                   help="rewrite this file's many-map tables from --run (bench/tables.py)")
    p.add_argument("--run", action="append", default=[], metavar="NAME=DIR",
                   help="the benchmark run (DIR/benchmark.json) of the table NAME")
    p.add_argument("--tables-only", action="store_true",
                   help="only rewrite the tables (--write), run no benchmark")
    args = p.parse_args()
    if args.write is not None:
        import tables

        text, done = tables.rewrite(args.write.read_text(), tables.parse_runs(args.run))
        args.write.write_text(text)
        print(f"wrote the tables {', '.join(done) or '(none)'} in {args.write}", flush=True)
    if args.tables_only:
        return 0
    parts = [f"machine: {machine()}", ""]
    print(parts[0], flush=True)
    failed = 0
    for name in args.only or BENCHMARKS:
        script, default, quick = BENCHMARKS[name]
        cmd = [sys.executable, str(HERE / script), *(quick if args.quick else default)]
        shown = " ".join(["python", f"bench/{script}", *cmd[2:]])
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        took = time.perf_counter() - t0
        block = [f"## {name}: `{shown}` ({took:.0f} s)", "", proc.stdout.rstrip(), ""]
        if proc.returncode != 0:
            failed += 1
            block += ["FAILED:", proc.stderr.strip()[-2000:], ""]
        parts += block
        print("\n".join(block), flush=True)
    if args.out is not None:
        args.out.write_text("\n".join(parts) + "\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
