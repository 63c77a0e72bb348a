"""The planner benchmark runs on a small case: every part timed, the stored plan the same."""

from __future__ import annotations

import subprocess
import sys

from _support import REPO


def test_planner_benchmark_small() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "bench" / "bench_planner.py"), "--maps", "2", "--size", "30"],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]  # the stored plans equal the computed
    rows = [line.split("|")[1:-1] for line in proc.stdout.splitlines()
            if line.startswith("| gen-")]
    assert [r[0].strip() for r in rows] == ["gen-5000", "gen-5001"]
    for r in rows:
        raster, graph, search, plan = (float(v) for v in r[3:7])
        assert 0 < raster + graph + search <= plan + 0.02  # four times rounded to 0.01 s
        assert int(r[2].replace(",", "")) > int(r[1].replace(",", ""))  # edges > nodes
