"""The scaling benchmark runs on small cases: both tables, every row, mj_step inside the step."""

from __future__ import annotations

import subprocess
import sys

from _support import REPO


def test_scaling_benchmark_small() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "bench" / "bench_scaling.py"), "--robots", "4", "8",
         "--maps", "30", "--dem-cells", "10000", "--seconds", "1"],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [line.split("|")[1:-1] for line in proc.stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| ---")]
    team = [r for r in rows if r[0].strip() in ("4", "8")]
    maps = [r for r in rows if r[0].strip().startswith(("fBm", "elevation file"))]
    assert [r[0].strip() for r in team] == ["4", "8"]
    assert [r[1].strip() for r in maps] == ["3,721", "10,000"]  # 61 x 61 and 100 x 100 cells
    for r in team:
        assert 0 < float(r[3]) < float(r[2])  # mj_step is part of the control step
    for r in maps:
        assert 0 < float(r[4]) < float(r[3])
