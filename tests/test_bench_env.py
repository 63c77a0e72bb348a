"""The environment's speed benchmark runs: both rates, the same episode on both sides."""

from __future__ import annotations

import subprocess
import sys

from _support import REPO


def test_env_benchmark_small() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "bench" / "bench_env.py"), "--scenario", "test-3",
         "--repeat", "1"], capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]  # the env took the runner's steps
    row = [line.split("|")[1:-1] for line in proc.stdout.splitlines()
           if line.startswith("| test-3")][0]
    steps, run_rate, env_rate, ratio = (float(v.replace(",", "")) for v in row[2:6])
    assert steps > 100 and run_rate > 0 and env_rate > 0
    assert abs(ratio - run_rate / env_rate) < 0.02 * ratio + 0.01
