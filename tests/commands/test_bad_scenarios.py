"""Bad scenario files give one line naming the problem and exit status 2 (evaluate, map)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from testbed import evaluate as evaluate_cli
from testbed import map as map_cli
from testbed import train as train_cli

from _support import one_line


@pytest.mark.parametrize(("section", "key", "value", "fragment"), [
    ("terrain", "resolution_m", 1e-320, "too large"),
    ("terrain", "size_m", 1e308, "too large"),
    ("traversability", "patch_half_width", 100000, "larger than"),
    ("limits", "max_time_s", 1e9, "control steps"),
    ("simulation", "settle_s", 1e7, "settle_s"),
    ("simulation", "timestep_s", 1e-7, "physics steps per control step"),
])
def test_scenario_value_beyond_what_runs(write_scenario, flat_doc, tmp_path, capsys,
                                         section: str, key: str, value: float,
                                         fragment: str) -> None:
    flat_doc.setdefault(section, {})[key] = value
    path = write_scenario(flat_doc)
    one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--physics", "kinematic", "--no-figures", "--out",
                                         str(tmp_path / "e")]), fragment)


def test_huge_elevations_are_rejected(write_scenario, flat_doc, tmp_path, capsys) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [13.0, 13.0], "radius": 2.0, "height_m": 1e300}]
    one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out",
                                    str(tmp_path / "m")]), "elevations beyond")
    z = np.zeros((40, 40))
    z[20, 20] = 1e308
    np.save(tmp_path / "z.npy", z)
    doc = {**flat_doc, "terrain": {"source": "file", "path": "z.npy", "resolution_m": 0.5}}
    doc["team"] = {"initial": [[2, 4], [4, 4], [4, 2], [2, 2]],
                   "target": [[17, 17], [17, 15], [15, 15], [15, 17]]}
    one_line(capsys, map_cli.main([str(write_scenario(doc)), "--out", str(tmp_path / "n")]),
              "elevations beyond")


@pytest.mark.parametrize("source", ["dem", "file"])
def test_terrain_paths_that_cannot_be_resolved(write_scenario, flat_doc, tmp_path, capsys,
                                               source: str) -> None:
    (tmp_path / "loop_a").symlink_to(tmp_path / "loop_b")
    (tmp_path / "loop_b").symlink_to(tmp_path / "loop_a")
    for path, fragment in (("a\0b.tif", "must be a file path"), ("", "must be a file path"),
                           (str(tmp_path / "loop_a"), "loop_a")):
        flat_doc["terrain"] = {"source": source, "path": path}
        if source == "file":
            flat_doc["terrain"]["resolution_m"] = 0.5
        capsys.readouterr()
        one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out",
                                        str(tmp_path / "m")]), fragment)


@pytest.mark.parametrize("name", ["../escape", "/tmp/abs", "a/b", "a\\b", ".", "..", "a\0b",
                                  "tab\there", "x" * 101, "pipe|name"])
def test_scenario_names_must_be_folder_names(write_scenario, flat_doc, tmp_path, capsys,
                                             name: str) -> None:
    """A name names an output folder, so it may not leave --out or break a file name."""
    flat_doc["name"] = name
    other = write_scenario({**flat_doc, "name": "other"})
    out = tmp_path / "nested" / "out"
    one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--scenario", str(other), "--physics", "kinematic",
                                         "--out", str(out)]), "name")
    assert not out.exists() and not any((tmp_path / "nested").glob("*"))


def _npy_with_header(path: Path, shape: tuple[int, ...], descr: str = "<f8") -> Path:
    """A .npy whose header declares a shape, followed by a few bytes only."""
    with open(path, "wb") as handle:
        np.lib.format.write_array_header_1_0(
            handle, {"descr": descr, "fortran_order": False, "shape": shape})
        handle.write(b"\0" * 800)
    return path


@pytest.mark.parametrize(("make", "fragment"), [
    (lambda p: _npy_with_header(p, (100_000, 100_000)), "too large"),
    (lambda p: np.save(p, np.zeros((5, 5), "m8[s]")), "real numbers"),
    (lambda p: np.savez(p.with_suffix(".npz"), a=np.zeros((5, 5))) or
     p.with_suffix(".npz").rename(p), "a .npz archive"),
    (lambda p: p.write_text("1 2 3\n4 5 6\n7 8 9\n"), "no NumPy header"),
], ids=["huge-header", "timedelta", "npz", "text"])
def test_npy_maps_are_checked_from_their_header(write_scenario, flat_doc, tmp_path, capsys,
                                                make: Any, fragment: str) -> None:
    make(tmp_path / "z.npy")
    flat_doc["terrain"] = {"source": "file", "path": "z.npy", "resolution_m": 0.5}
    path = write_scenario(flat_doc)
    one_line(capsys, map_cli.main([str(path), "--out", str(tmp_path / "m")]), fragment,
              "z.npy")


def test_world_errors_name_the_scenario_file(write_scenario, flat_doc, tmp_path, capsys) -> None:
    good = write_scenario(flat_doc)
    flat_doc["team"]["initial"] = [[-3, 6], [-1, 6], [-1, 4], [-3, 4]]
    bad = write_scenario(flat_doc, "off_the_map.toml")
    one_line(capsys, evaluate_cli.main(["--scenario", str(good), "--scenario", str(bad),
                                         "--physics", "kinematic", "--out", str(tmp_path / "e")]),
              "off_the_map.toml: ", "outside the map")


def test_a_model_mujoco_refuses_isone_line(write_scenario, flat_doc, tmp_path, capsys) -> None:
    flat_doc["object"] = {"clearance_m": 1e-9}  # the struts collapse to a point
    path = write_scenario(flat_doc)
    one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--no-figures", "--out", str(tmp_path / "e")]),
              "MuJoCo cannot build this scenario's model", path.name)
    one_line(capsys, train_cli.main(["--scenarios", str(path), "--population", "4",
                                      "--generations", "0", "--out", str(tmp_path / "t")]),
              "MuJoCo cannot build")
    assert not (tmp_path / "t" / "run.json").exists()


def test_unstable_physics_prints_nothing(write_scenario, flat_doc, tmp_path) -> None:
    """MuJoCo's instability warnings end the episode as "physics"; they are not printed and
    no MUJOCO_LOG.TXT is written."""
    flat_doc["simulation"] = {"gravity_mps2": 1e300}
    flat_doc["limits"]["max_time_s"] = 2
    run = subprocess.run([sys.executable, "-m", "testbed.evaluate", "--scenario",
                          str(write_scenario(flat_doc)), "--controller", "apf", "--no-figures",
                          "--out", str(tmp_path / "e")], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stderr == "", run.stderr[-2000:]
    assert json.loads((tmp_path / "e" / "metrics.json").read_text())["reason"] == "physics"
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


_FLAT_TERRAIN = {"source": "features", "size_m": 30.0, "resolution_m": 0.5, "base": "flat"}


@pytest.mark.parametrize(("edit", "fragments"), [
    ({"prior": {**_FLAT_TERRAIN, "relief": 1.0}}, ("[prior]: unknown key 'relief'",)),
    ({"prior": {**_FLAT_TERRAIN, "rocks": {"abundance": 0.1, "seed": 1}}},
     ("[prior]: unknown key 'rocks'",)),
    ({"prior": {**_FLAT_TERRAIN, "size_m": [30.0, 20.0]}},
     ("[prior]: the prior map covers 0..30 x 0..20 m", "less than the terrain's")),
    ({"prior": {"source": "file", "path": "missing.npy", "resolution_m": 1.0}},
     ("[prior]", "missing.npy")),
    ({"rocks": {"abundance": 0.1, "seed": 1, "size": 2}}, ("[terrain.rocks]: unknown key 'size'",)),
    ({"rocks": {"abundance": 1.5, "seed": 1}}, ("[terrain.rocks].abundance", "[0, 1]")),
    ({"rocks": {"abundance": -0.1, "seed": 1}},
     ("[terrain.rocks].abundance must not be negative",)),
    ({"rocks": {"abundance": 0.1, "seed": 1, "diameter_m": [2.0, 1.0]}},
     ("[terrain.rocks].diameter_m = [2, 1] is an empty range",)),
    ({"rocks": {"abundance": 0.1, "seed": 1, "diameter_m": [0.0, 1.0]}},
     ("[terrain.rocks].diameter_m must be positive",)),
    ({"rocks": {"abundance": 0.1, "seed": 1, "height_ratio": 0.0}},
     ("[terrain.rocks].height_ratio must be positive",)),
    ({"rocks": {"abundance": 0.1}}, ("[terrain.rocks]: missing required key 'seed'",)),
    ({"sensing": {"range": 10.0}}, ("[sensing]: unknown key 'range'",)),
    ({"sensing": {"range_m": -1.0}}, ("[sensing].range_m must be positive",)),
    ({"sensing": {"range_m": 0.5}}, ("[sensing].range_m (0.5) must exceed",
                                     "collision_threshold_m (1)")),
    ({"sensing": {"range_m": "far"}}, ("[sensing].range_m must be a number",)),
], ids=["prior-key", "prior-rocks", "prior-small", "prior-missing", "rocks-key",
        "abundance-high", "abundance-negative", "diameters-empty", "diameter-zero",
        "height-ratio", "rocks-seed", "sensing-key", "range-negative", "range-short",
        "range-type"])
def test_bad_prior_rocks_and_sensing(write_scenario, flat_doc, tmp_path, capsys,
                                     edit: dict[str, Any], fragments: tuple[str, ...]) -> None:
    """Each is one line naming the problem, exit status 2, from evaluate and from map."""
    if "rocks" in edit:
        flat_doc["terrain"]["rocks"] = edit["rocks"]
    else:
        flat_doc.update(edit)
    path = write_scenario(flat_doc)
    one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--physics", "kinematic", "--no-figures", "--out",
                                         str(tmp_path / "e")]), path.name, *fragments)
    one_line(capsys, map_cli.main([str(path), "--out", str(tmp_path / "m")]), path.name,
             *fragments)
