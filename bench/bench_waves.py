"""Benchmark: a benchmark run's chunks in waves of one per worker against streamed to them.

Run: ``python bench/bench_waves.py --rows DIR/rows.jsonl [--scale 0.01] [--workers 2]``.

Each map of a finished benchmark run (``--chunk 1``) becomes a chunk that sleeps for its
measured time (the yardstick's plan and every episode's wall time in its rows) times
``--scale``. The process pool then runs those chunks twice, in the run's map order: in waves
of ``--workers`` chunks, each wave waiting for its slowest (as the benchmark ran before it
streamed, and as `testbed.training.executors.as_finished` runs an executor with only
``map_chunks``), then streamed, a free worker taking the next chunk at once (``iter_chunks``).
Printed: both wall times and their ratio, beside what list scheduling of the same times
predicts for each. The sleeps stand for the work, so what is measured is the scheduling
alone, on the run's own spread of map times.
"""

from __future__ import annotations

import argparse
import heapq
import time
from pathlib import Path

from testbed.results.rows import read_rows
from testbed.training.executors import ProcessExecutor, as_finished


class _Waves:
    """The pool seen through ``map_chunks`` alone: `as_finished` runs it in waves."""

    def __init__(self, pool: ProcessExecutor) -> None:
        self.pool, self.n_workers = pool, pool.n_workers

    def map_chunks(self, fn, chunks):  # noqa: ANN001, ANN201
        return self.pool.map_chunks(fn, chunks)


def map_times(rows_file: Path) -> list[float]:
    """Each map's measured wall time [s] (its plan and its episodes), in the run's map order:
    the generated maps by seed, then the scenario files (in the order their rows came)."""
    rows = read_rows(rows_file.parent)  # the run's folder: its rows file, as a resume reads it
    maps = [r for r in rows if r["controller"] == "map"]
    spent = {m["map"]: m["plan_wall_s"] for m in maps}
    for r in rows:
        if r["controller"] != "map":
            spent[r["map"]] += r["wall_s"]
    kind = [m["item"].partition(":") for m in maps]
    order = sorted(range(len(maps)), key=lambda i: (0, int(kind[i][2]), 0) if kind[i][0] == "seed"
                   else (1, 0, i))
    return [spent[maps[i]["map"]] for i in order]


def predicted(times: list[float], workers: int) -> tuple[float, float]:
    """(waves, streamed) wall time that list scheduling gives for these chunk times."""
    waves = sum(max(times[i:i + workers]) for i in range(0, len(times), workers))
    free = [0.0] * workers
    for t in times:
        heapq.heappush(free, heapq.heappop(free) + t)
    return waves, max(free)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=Path, required=True, help="a benchmark run's rows.jsonl "
                   "(DIR/rows.jsonl)")
    p.add_argument("--scale", type=float, default=0.01, help="sleep this times each map's time")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    times = map_times(args.rows)
    sleeps = [t * args.scale for t in times]
    with ProcessExecutor(n_workers=args.workers) as pool:
        pool.map_chunks(time.sleep, [0.0] * args.workers)  # start the workers first
        walls = {}
        for name, executor in (("waves", _Waves(pool)), ("streamed", pool)):
            t0 = time.perf_counter()
            done = sum(1 for _ in as_finished(executor, time.sleep, sleeps))
            walls[name] = time.perf_counter() - t0
            assert done == len(sleeps)
    waves, streamed = predicted(sleeps, args.workers)
    print(f"{len(times)} maps, {sum(times):,.0f} s of measured work, scaled by {args.scale:g}, "
          f"{args.workers} workers")
    print(f"waves {walls['waves']:.1f} s (list scheduling {waves:.1f}), streamed "
          f"{walls['streamed']:.1f} s ({streamed:.1f}): waves take "
          f"{walls['waves'] / walls['streamed']:.2f} times as long")


if __name__ == "__main__":
    main()
