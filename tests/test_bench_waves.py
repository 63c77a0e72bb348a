"""The waves-against-streaming benchmark: its chunk times and list scheduling's prediction."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from _support import REPO, bench_module


def waves_module():  # noqa: ANN201 - bench/bench_waves.py, a script, as a module
    return bench_module("bench_waves")


def _rows(tmp_path: Path) -> Path:
    """Three maps, written out of order as streamed chunks are: seed 10 (1 s of plan, 2 s
    and 1 s of episodes), seed 2 (0.5 + 0.5) and seed 9 (1 + 0)."""
    rows = [{"controller": "map", "map": "gen-10", "item": "seed:10", "plan_wall_s": 1.0},
            {"controller": "apf", "map": "gen-10", "wall_s": 2.0},
            {"controller": "planner", "map": "gen-10", "wall_s": 1.0},
            {"controller": "map", "map": "gen-2", "item": "seed:2", "plan_wall_s": 0.5},
            {"controller": "apf", "map": "gen-2", "wall_s": 0.5},
            {"controller": "map", "map": "gen-9", "item": "seed:9", "plan_wall_s": 1.0}]
    path = tmp_path / "rows.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_each_maps_time_is_its_plan_and_episodes_in_seed_order(tmp_path: Path) -> None:
    assert waves_module().map_times(_rows(tmp_path)) == [1.0, 1.0, 4.0]  # seeds 2, 9, 10


def test_list_scheduling_of_waves_and_of_streamed_chunks() -> None:
    predicted = waves_module().predicted
    # waves: max(3, 1) + max(1, 1); streamed: 3 on one worker, 1 + 1 + 1 on the other
    assert predicted([3.0, 1.0, 1.0, 1.0], 2) == (4.0, 3.0)
    assert predicted([1.0, 1.0, 1.0], 1) == (3.0, 3.0)  # one worker: no difference
    assert predicted([2.0, 2.0, 2.0], 3) == (2.0, 2.0)


def test_the_benchmark_runs(tmp_path: Path) -> None:
    """It runs a run's rows both ways and prints list scheduling's prediction beside each (the
    times measured are not checked: speed goes in BENCHMARKS.md, not in tests)."""
    out = subprocess.run([sys.executable, str(REPO / "bench" / "bench_waves.py"), "--rows",
                          str(_rows(tmp_path)), "--scale", "0.1"],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert "3 maps, 6 s of measured work" in out
    assert "(list scheduling 0.5)" in out and "streamed" in out  # max(0.1, 0.1) + 0.4
