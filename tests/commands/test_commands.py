"""The map and evaluate command lines: files written, keys present, orientation kept."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbed import evaluate as evaluate_cli
from testbed import map as map_cli
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

from _support import one_line


def test_map_cli_writes_arrays_png_and_scene(write_scenario, flat_doc, tmp_path) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [20.0, 8.0], "radius": 2.0, "height_m": 2.0}]
    path = write_scenario(flat_doc)
    out = tmp_path / "map"
    assert map_cli.main([str(path), "--out", str(out)]) == 0
    for name in ("elevation.npy", "slope_deg.npy", "traversable.npy", "map.png", "scene.xml"):
        assert (out / name).stat().st_size > 0
    z = np.load(out / "elevation.npy")
    trav = np.load(out / "traversable.npy")
    assert z.shape == trav.shape == (61, 61)
    # same orientation as the "file" source: row = y / res, column = x / res
    assert z[16, 40] == z.max()
    assert not trav[16, 40 + 5]  # the flank, 2.5 m east of the centre
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    assert model.nu == 8


def test_evaluate_cli_outputs(write_scenario, flat_doc, tmp_path) -> None:
    path = write_scenario(flat_doc)
    out = tmp_path / "ev"
    assert evaluate_cli.main(["--scenario", str(path), "--controller", "apf", "--out",
                              str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("success", "collided", "reason", "time_s", "path_length_m",
                "path_length_total_m", "straight_line_total_m", "final_error_m",
                "min_obstacle_distance_m", "max_abs_roll_deg", "max_abs_pitch_deg", "energy_j"):
        assert key in metrics
    assert metrics["success"] is True
    hist = np.load(out / "history.npz")
    n = len(hist["t"])
    assert hist["robot_pos"].shape == (n, 4, 3)
    assert hist["commands"].shape == (n, 4, 2)
    assert hist["box_pos"].shape == (n, 3) and hist["box_quat"].shape == (n, 4)
    assert hist["box_rpy"].shape == (n, 3)
    assert hist["obstacle_distance"].shape == (n, 4)
    for fig in ("trajectory.png", "positions.png", "obstacle_distance.png", "attitude.png"):
        assert (out / fig).stat().st_size > 10_000


def test_evaluate_kinematic_and_several(write_scenario, flat_doc, tmp_path) -> None:
    a = write_scenario(flat_doc, "a.toml")
    flat_doc["name"] = "other"
    b = write_scenario(flat_doc, "b.toml")
    out = tmp_path / "ev"
    assert evaluate_cli.main(["--scenario", str(a), "--scenario", str(b), "--physics",
                              "kinematic", "--controller", "apf", "--out", str(out),
                              "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [m["scenario"] for m in summary] == ["flat", "other"]
    assert (out / "other" / "metrics.json").exists()
    assert summary[0]["energy_j"] is None


def test_evaluate_with_a_fault_records_it(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: ANN001
    """A stuck command, drawn from --fault-seed, changes the run and is in metrics.json."""
    from testbed.episodes.faults import fault_draw

    path = write_scenario(flat_doc)
    base = ["--scenario", str(path), "--physics", "kinematic", "--controller", "apf",
            "--no-figures"]
    assert evaluate_cli.main([*base, "--out", str(tmp_path / "clean")]) == 0
    assert evaluate_cli.main([*base, "--fault", "stuck-command", "--fault-seed", "3",
                              "--out", str(tmp_path / "stuck")]) == 0
    clean = json.loads((tmp_path / "clean" / "metrics.json").read_text())
    stuck = json.loads((tmp_path / "stuck" / "metrics.json").read_text())
    robot, onset = fault_draw(3, "flat", 4, flat_doc["limits"]["max_time_s"])
    assert "fault" not in clean
    assert stuck["fault"]["fault"] == "stuck-command" and stuck["fault"]["robot"] == robot
    assert stuck["fault"]["onset_s"] == pytest.approx(onset, abs=0.1)
    assert stuck["path_length_total_m"] != clean["path_length_total_m"]
    capsys.readouterr()
    try:
        code = evaluate_cli.main([*base, "--fault", "delay=1.5", "--out", str(tmp_path / "x")])
    except SystemExit as exc:
        code = exc.code
    one_line(capsys, code, "whole number")


def test_bad_controller_file(write_scenario, flat_doc, tmp_path, capsys) -> None:
    path = write_scenario(flat_doc)
    bad = tmp_path / "c.json"
    for text, expected in (("{nope", "not valid JSON"), ('{"type": "neural"}', "unknown"),
                           ('{"type": "apf", "params": {"k_rap": 1}}', "k_rap")):
        bad.write_text(text)
        code = evaluate_cli.main(["--scenario", str(path), "--controller", str(bad), "--out",
                                  str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and expected in err[0]
    assert evaluate_cli.main(["--scenario", str(path), "--controller", str(tmp_path / "none"),
                              "--out", str(tmp_path / "o")]) == 2


def test_module_entry_point_exit_status(tmp_path: Path) -> None:
    """As a user runs it: `python -m testbed.map` on a missing file exits 2 in one line."""
    proc = subprocess.run([sys.executable, "-m", "testbed.map", str(tmp_path / "x.toml"),
                           "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr


def test_world_from_cli_scenario_matches(write_scenario, flat_doc) -> None:
    world = build_world(load_scenario(write_scenario(flat_doc)))
    assert world.tmap.traversable.all()


def test_map_cli_writes_the_prior_and_the_rocks(write_scenario, flat_doc, tmp_path) -> None:
    """With [terrain.rocks], the prior map (the rocks of detect_m and more) is written beside
    the truth, with rocks.csv; with neither rocks nor a [prior], none of it."""
    out = tmp_path / "plain"
    assert map_cli.main([str(write_scenario(flat_doc)), "--out", str(out)]) == 0
    assert not list(out.glob("prior_*")) and not (out / "rocks.csv").exists()
    flat_doc["terrain"]["rocks"] = {"abundance": 0.19, "seed": 4, "detect_m": 1.0}
    path = write_scenario(flat_doc)
    world = build_world(load_scenario(path))
    out = tmp_path / "map"
    assert map_cli.main([str(path), "--out", str(out)]) == 0
    for name in ("prior_map.png", "map.png", "scene.xml"):
        assert (out / name).stat().st_size > 0
    np.testing.assert_array_equal(np.load(out / "prior_elevation.npy"),
                                  world.prior_elevation.elevation)
    np.testing.assert_array_equal(np.load(out / "prior_traversable.npy"),
                                  world.prior_tmap.traversable)
    np.testing.assert_array_equal(np.load(out / "elevation.npy"), world.elevation.elevation)
    lines = (out / "rocks.csv").read_text().splitlines()
    assert lines[0] == "x,y,diameter,height,mapped" and len(lines) == len(world.rocks) + 1
    table = np.loadtxt(out / "rocks.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 2], world.rocks.diameter, atol=1e-6)
    np.testing.assert_array_equal(table[:, 4], world.rocks.diameter >= 1.0)
    assert 0 < table[:, 4].sum() < len(table)
    del flat_doc["team"], flat_doc["limits"]  # a map being prepared: its rocks, unkept-clear
    out = tmp_path / "bare"
    assert map_cli.main([str(write_scenario(flat_doc)), "--out", str(out)]) == 0
    assert (out / "prior_map.png").exists() and (out / "rocks.csv").exists()
    assert not np.array_equal(np.load(out / "prior_elevation.npy"), np.load(
        out / "elevation.npy"))


def test_map_cli_analyses_a_terrain_without_a_team(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: E501
    """A map being prepared has no [team] (nor [limits]) yet: its traversability map is what
    a user needs to choose start and target cells."""
    del flat_doc["team"], flat_doc["limits"]
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [20.0, 8.0], "radius": 2.0, "height_m": 2.0}]
    out = tmp_path / "map"
    assert map_cli.main([str(write_scenario(flat_doc)), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "no [team]" in printed and "grid: 61 rows x 61 columns, dx 0.5 m, dy 0.5 m" in printed
    assert not (out / "scene.xml").exists()
    trav = np.load(out / "traversable.npy")
    assert trav.shape == (61, 61) and not trav[16, 45] and trav[0, 0]
    flat_doc["teem"] = {}  # an unknown section is still an error
    assert map_cli.main([str(write_scenario(flat_doc)), "--out", str(out)]) == 2
    assert "unknown key 'teem'" in capsys.readouterr().err


def test_map_cli_writes_the_grid_of_a_dem(write_scenario, flat_doc, tmp_path, capsys) -> None:
    """The MOLA crop has non-square cells (about 141 m x 463 m) and a window counted from the
    raster's top row: grid.json says dx, dy, and where cell [0, 0] is in the CRS."""
    from _support import MOLA_DEM

    doc = {"name": "mola", "terrain": {"source": "dem", "path": str(MOLA_DEM),
                                       "window": [150, 200, 120, 120]},
           "traversability": {"patch_half_width": 2, "max_slope_deg": 3.0}}
    out = tmp_path / "map"
    assert map_cli.main([str(write_scenario(doc)), "--out", str(out)]) == 0
    grid = json.loads((out / "grid.json").read_text())
    assert grid["shape"] == [120, 120]
    assert 135 < grid["dx_m"] < 146 and 460 < grid["dy_m"] < 466
    crs = grid["crs"]
    assert "Mars_2000" in crs["crs"] and crs["units"] == "degree"
    assert crs["window"] == [150, 200, 120, 120] and crs["raster_size"] == [400, 518]
    # cell [0, 0] is the window's bottom-left pixel: column 150, raster row 200 + 120 - 1
    import rasterio

    with rasterio.open(MOLA_DEM) as ds:
        lon, lat = ds.xy(200 + 120 - 1, 150)  # the pixel centre (row, column)
    assert crs["origin"] == pytest.approx([lon, lat], abs=1e-9)
    assert "dx 140.5" in capsys.readouterr().out


_HEAVY = ("mujoco", "scipy", "matplotlib", "numpy", "rasterio", "deap", "skfuzzy")
_HELP = """
import contextlib, io, runpy, sys
sys.argv = ["x", "--help"]
with contextlib.redirect_stdout(io.StringIO()):
    try:
        runpy.run_module("testbed.{name}", run_name="__main__")
    except SystemExit:
        pass
print(" ".join(m for m in {heavy!r} if m in sys.modules))
"""


@pytest.mark.parametrize("name", ["map", "evaluate", "report", "render", "benchmark", "generate",
                                  "train"])
def test_help_imports_no_numerics(name: str) -> None:
    """``--help`` (and a usage error) comes back at once: no command imports MuJoCo, NumPy
    or SciPy before its arguments are parsed (see BENCHMARKS.md for the times)."""
    out = subprocess.run([sys.executable, "-c", _HELP.format(name=name, heavy=_HEAVY)],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
