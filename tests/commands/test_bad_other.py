"""render and the scripts: bad input gives one line and exit status 2."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from _support import REPO, save_history


def _render(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "testbed.render", *args], env=env,
                          capture_output=True, text=True, timeout=300)


def test_bad_render_inputs(write_scenario, flat_doc, tmp_path) -> None:
    scenario = write_scenario(flat_doc)
    base = ["--scenario", str(scenario), "--physics", "kinematic"]
    cases = [
        (["--max-seconds", "nan", "--out", str(tmp_path / "a.mp4")], "--max-seconds"),
        (["--max-seconds", "-1", "--out", str(tmp_path / "a.mp4")], "--max-seconds"),
        (["--speed", "inf", "--out", str(tmp_path / "a.mp4")], "--speed"),
        (["--width", "100000", "--out", str(tmp_path / "a.mp4")], "px a side"),
        (["--out", str(tmp_path / "a.gif")], "must end in"),
        (["--fault", "sun-storm", "--out", str(tmp_path / "a.mp4")], "unknown fault"),
        (["--fault", "delay=-2", "--out", str(tmp_path / "a.mp4")], "delay=STEPS"),
        (["--out", str(tmp_path)], "existing directory"),
        (["--history", str(save_history(tmp_path / "empty.npz", 0)), "--out",
          str(tmp_path / "a.mp4")], "at least one sample"),
        (["--history", str(save_history(tmp_path / "short.npz", box_quat=np.zeros((3, 4)))),
          "--out", str(tmp_path / "a.mp4")], "'box_quat'"),
    ]
    for extra, fragment in cases:
        proc = _render([*base, *extra])
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (extra, proc.stderr[-1500:])
        assert fragment in lines[0], (extra, lines[0])


@pytest.mark.parametrize(("script", "args", "fragment"), [
    ("design_map.py", ["--scenarios", "nope"], "not found"),
    ("design_map.py", ["--seeds", "a", "b"], "--seeds"),
    ("design_map.py", ["--hurst", "2"], "--hurst"),
    ("design_map.py", ["--relief", "-1"], "--relief"),
    ("design_map.py", ["--optimal-share", "3"], "--optimal-share"),
    ("design_map.py", ["--seeds", "5", "2"], "empty range"),
    ("design_map.py", ["--clearance", "-1"], "--clearance"),
    ("clearance_profile.py", ["--clearance", "-1"], "--clearance"),
    ("design_test_map.py", ["--steps", "0"], "--steps"),
], ids=["missing-scenario", "seed-text", "hurst", "relief", "share", "seed-range",
        "design-clearance", "clearance", "test-map-steps"])
def test_scripts_refuse_bad_input_inone_line(tmp_path, script: str, args: list[str],
                                              fragment: str) -> None:
    repo = REPO
    run = subprocess.run([sys.executable, str(repo / "scripts" / script), *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    err = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(err) == 1 and fragment in err[0], run.stderr


def test_design_map_refuses_a_scenario_the_paper_has_no_ratio_for(write_scenario, flat_doc,
                                                                  tmp_path) -> None:
    repo = REPO
    run = subprocess.run([sys.executable, str(repo / "scripts" / "design_map.py"), "--scenarios",
                          str(write_scenario(flat_doc))], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and "not one of the paper's scenarios" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
