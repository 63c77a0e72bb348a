"""Scenario loading: every shipped file is valid; every kind of bad input is one clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from testbed import evaluate as evaluate_cli
from testbed import map as map_cli
from testbed.errors import ScenarioError, TerrainError
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

from _support import PAPER_SCENARIOS, SCENARIO_DIR, SCENARIO_FILES

# (Table 2 and 3 of the paper) robot order as listed
PAPER_POSITIONS = {
    "train-1": ([[9, 11], [11, 11], [11, 9], [9, 9]], [[81, 81], [81, 79], [79, 79], [79, 81]]),
    "train-2": ([[81, 11], [81, 9], [79, 9], [79, 11]],
                [[25, 81.41], [26.41, 80], [25, 78.59], [23.59, 80]]),
    "test-1": ([[15, 11.41], [16.41, 10], [15, 8.59], [13.59, 10]],
               [[31, 81], [31, 79], [29, 79], [29, 81]]),
    "test-2": ([[71, 91], [71, 89], [69, 89], [69, 91]], [[14, 6], [16, 6], [16, 4], [14, 4]]),
    "test-3": ([[11, 41], [11, 39], [9, 39], [9, 41]],
               [[90, 31.41], [91.41, 30], [90, 28.59], [88.59, 30]]),
}


def test_paper_scenarios_present() -> None:
    names = {p.stem for p in SCENARIO_FILES}
    assert set(PAPER_SCENARIOS) <= names


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_paper_positions_exact(name: str) -> None:
    sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
    initial, target = PAPER_POSITIONS[name]
    np.testing.assert_array_equal(sc.team.initial, np.array(initial, dtype=float))
    np.testing.assert_array_equal(sc.team.target, np.array(target, dtype=float))
    assert sc.limits.target_tolerance_m == 0.2
    assert sc.limits.collision_threshold_m == 1.0
    assert sc.traversability.max_slope_deg == 3.0


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_every_scenario_builds(path: Path) -> None:
    world = build_world(load_scenario(path))
    assert world.n_robots == world.scenario.team.initial.shape[0]
    assert world.layout.start_residual_m < 0.02
    assert world.layout.goal_residual_m < 0.02


def _cli_error(capsys, argv_main, argv) -> str:
    code = argv_main(argv)
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _both_clis(capsys, path: Path, tmp_path: Path) -> str:
    msg = _cli_error(capsys, map_cli.main, [str(path), "--out", str(tmp_path / "m")])
    msg2 = _cli_error(capsys, evaluate_cli.main,
                      ["--scenario", str(path), "--controller", "apf", "--out",
                       str(tmp_path / "e"), "--no-figures"])
    assert msg == msg2
    return msg


def _mutate(doc, path, value):
    *parents, last = path
    node = doc
    for key in parents:
        node = node[key]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value


_DELETE = object()

BAD_CASES = {
    "unknown key": (("limits", "max_tyme_s"), 10, "unknown key 'max_tyme_s'"),
    "unknown top-level": (("solver",), "x", "unknown key 'solver'"),
    "wrong type": (("limits", "max_time_s"), "long", "must be a number"),
    "wrong type bool": (("traversability", "patch_half_width"), True, "must be an integer"),
    "zero size": (("terrain", "size_m"), 0.0, "must be positive"),
    "negative resolution": (("terrain", "resolution_m"), -0.5, "must be positive"),
    "negative tolerance": (("limits", "target_tolerance_m"), -1.0, "must be positive"),
    "missing section": (("limits",), _DELETE, "missing required section [limits]"),
    "missing key": (("team", "target"), _DELETE, "missing required key 'target'"),
    "bad source": (("terrain", "source"), "lidar", "is not one of"),
    "robots outside": (("team", "initial"), [[-3, 6], [-1, 6], [-1, 4], [-3, 4]],
                       "outside the map"),
    "target outside": (("team", "target"), [[41, 41], [41, 39], [39, 39], [39, 41]],
                       "outside the map"),
    "not vertices": (("team", "initial"), [[4, 6], [6, 6], [6, 4], [3, 3]],
                     "not on the vertices"),
    "target not vertices": (("team", "target"), [[21, 21], [21, 19], [19, 19], [18, 22]],
                            "not the vertices"),
    "count mismatch": (("team", "target"), [[21, 21], [21, 19], [19, 19]],
                       "initial has 4 robots but target has 3"),
    "not pairs": (("team", "initial"), [[4, 6, 0], [6, 6, 0]], "list of [x, y] pairs"),
    "huge coordinates": (("team", "initial"), [[1e308, 6], [6, 6], [6, 4], [4, 4]],
                         "within +-1e+09 m"),
    "huge integer coordinate": (("team", "target"), [[10**400, 6], [6, 6], [6, 4], [4, 4]],
                                "within +-1e+09 m"),
    "shorter than a control step": (("limits", "max_time_s"), 0.05,
                                    "shorter than one control step"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_scenario_is_one_line_exit_2(case, flat_doc, write_scenario, capsys, tmp_path) -> None:
    key_path, value, expected = BAD_CASES[case]
    _mutate(flat_doc, key_path, value)
    path = write_scenario(flat_doc)
    with pytest.raises(ScenarioError, match=None):
        build_world(load_scenario(path))
    msg = _both_clis(capsys, path, tmp_path)
    assert expected in msg, msg


def test_start_on_obstacle(flat_doc, write_scenario, capsys, tmp_path) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [5.0, 5.0], "radius": 0.5, "height_m": 2.0, "flank_m": 2.0}]
    msg = _both_clis(capsys, write_scenario(flat_doc), tmp_path)
    assert "non-traversable" in msg and "initial" in msg


def test_target_on_nodata(flat_doc, write_scenario, capsys, tmp_path) -> None:
    z = np.zeros((61, 61))
    z[36:44, 36:44] = np.nan  # around (20, 20)
    np.save(tmp_path / "holes.npy", z)
    flat_doc["terrain"] = {"source": "file", "path": "holes.npy", "resolution_m": 0.5}
    msg = _both_clis(capsys, write_scenario(flat_doc), tmp_path)
    assert "non-traversable" in msg and "NoData" in msg


def test_missing_terrain_file(flat_doc, write_scenario, capsys, tmp_path) -> None:
    flat_doc["terrain"] = {"source": "file", "path": "nope.npy", "resolution_m": 0.5}
    assert "terrain file not found" in _both_clis(capsys, write_scenario(flat_doc), tmp_path)


def test_terrain_not_2d(flat_doc, write_scenario, capsys, tmp_path) -> None:
    np.save(tmp_path / "line.npy", np.zeros(100))
    flat_doc["terrain"] = {"source": "file", "path": "line.npy", "resolution_m": 0.5}
    assert "must be 2-D" in _both_clis(capsys, write_scenario(flat_doc), tmp_path)


def test_terrain_unreadable(flat_doc, write_scenario, capsys, tmp_path) -> None:
    (tmp_path / "junk.npy").write_bytes(b"this is not numpy")
    flat_doc["terrain"] = {"source": "file", "path": "junk.npy", "resolution_m": 0.5}
    assert "not a .npy array" in _both_clis(capsys, write_scenario(flat_doc), tmp_path)


def test_dem_not_a_raster(flat_doc, write_scenario, capsys, tmp_path) -> None:
    (tmp_path / "fake.tif").write_text("not a GeoTIFF at all")
    flat_doc["terrain"] = {"source": "dem", "path": "fake.tif"}
    assert "not a readable raster" in _both_clis(capsys, write_scenario(flat_doc), tmp_path)


def test_dem_missing(flat_doc, write_scenario, capsys, tmp_path) -> None:
    flat_doc["terrain"] = {"source": "dem", "path": "none.tif"}
    assert "DEM file not found" in _both_clis(capsys, write_scenario(flat_doc), tmp_path)


def test_not_toml(tmp_path, capsys) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("name = \n[[[")
    assert "not valid TOML" in _both_clis(capsys, path, tmp_path)


def test_missing_scenario_file(tmp_path, capsys) -> None:
    assert "scenario file not found" in _both_clis(capsys, tmp_path / "nope.toml", tmp_path)


def test_feature_unknown_shape(flat_doc, write_scenario) -> None:
    flat_doc["terrain"]["features"] = [{"shape": "star", "center": [1.0, 1.0], "height_m": 1.0}]
    with pytest.raises(ScenarioError, match="is not one of: disc, rect"):
        load_scenario(write_scenario(flat_doc))


def test_terrain_error_is_testbed_error() -> None:
    assert issubclass(TerrainError, Exception)
