"""Bad input to every CLI gives one line on stderr and exit status 2, before any long work."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from testbed import evaluate as evaluate_cli
from testbed import map as map_cli
from testbed import sweep as sweep_cli
from testbed import train as train_cli
from testbed.errors import TerrainError
from testbed.terrain import load_dem

from conftest import MOLA_DEM


def _one_line(capsys, code: int, *fragments: str) -> str:  # noqa: ANN001
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1, err
    for fragment in fragments:
        assert fragment in err[0], err[0]
    return err[0]


# --- output paths ------------------------------------------------------------------------------

def test_output_directory_that_is_a_file(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: ANN001
    path = write_scenario(flat_doc)
    taken = tmp_path / "taken"
    taken.write_text("x")
    _one_line(capsys, map_cli.main([str(path), "--out", str(taken)]), "existing file")
    _one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--out", str(taken / "sub")]), "cannot write")


def test_unwritable_output_fails_before_the_episodes(write_scenario, flat_doc, tmp_path,  # noqa: ANN001
                                                     capsys, monkeypatch) -> None:
    path = write_scenario(flat_doc)
    taken = tmp_path / "taken"
    taken.write_text("x")
    ran = []
    monkeypatch.setattr(evaluate_cli, "run_episodes", lambda *a, **k: ran.append(1))
    _one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--out", str(taken)]), "existing file")
    assert not ran


# --- options -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("option", "value", "fragment"), [
    ("--population", "0", "at least 2"), ("--population", "-3", "at least 2"),
    ("--generations", "-1", "at least 0"), ("--stall", "0", "at least 1"),
    ("--seed", "-1", "at least 0"), ("--seed", "abc", "not an integer"),
    ("--chunk-size", "0", "at least 1"), ("--workers", "0", "at least 1"),
])
def test_bad_training_option(tmp_path, capsys, option: str, value: str, fragment: str) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit) as exc:
        train_cli.main([option, value, "--out", str(tmp_path / "run")])
    _one_line(capsys, exc.value.code, option, fragment)
    assert not (tmp_path / "run").exists()


def test_zero_generations_trains_none(tmp_path, write_scenario, flat_doc) -> None:  # noqa: ANN001
    """--generations 0 evaluates the first generation only (it used to mean the default)."""
    path = write_scenario(flat_doc)
    assert train_cli.main(["--scenarios", str(path), "--physics", "kinematic", "--population",
                           "4", "--generations", "0", "--out", str(tmp_path / "r")]) == 0
    doc = json.loads((tmp_path / "r" / "controller.json").read_text())
    assert doc["training"]["ga"]["generations"] == 0
    assert doc["training"]["generations_run"] <= 1


@pytest.mark.parametrize("argv", [["--maps", "0"], ["--seed", "-5"], ["--physics", "bogus"]])
def test_bad_sweep_option(tmp_path, capsys, argv: list[str]) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit) as exc:
        sweep_cli.main([*argv, "--out", str(tmp_path / "s")])
    _one_line(capsys, exc.value.code, argv[0])


def test_missing_required_argument_is_one_line(capsys) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit) as exc:
        map_cli.main([])
    _one_line(capsys, exc.value.code, "required")


def _render(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "testbed.render", *args], env=env,
                          capture_output=True, text=True, timeout=300)


def _history(path: Path, n: int = 10, **override: Any) -> Path:
    arrays = {"t": np.arange(n) * 0.1, "robot_pos": np.zeros((n, 4, 3)),
              "box_pos": np.zeros((n, 3)), "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}
    np.savez(path, **{**arrays, **override})
    return path


def test_bad_render_inputs(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    scenario = write_scenario(flat_doc)
    base = ["--scenario", str(scenario), "--physics", "kinematic"]
    cases = [
        (["--max-seconds", "nan", "--out", str(tmp_path / "a.mp4")], "--max-seconds"),
        (["--max-seconds", "-1", "--out", str(tmp_path / "a.mp4")], "--max-seconds"),
        (["--speed", "inf", "--out", str(tmp_path / "a.mp4")], "--speed"),
        (["--width", "100000", "--out", str(tmp_path / "a.mp4")], "px a side"),
        (["--out", str(tmp_path / "a.gif")], "must end in"),
        (["--out", str(tmp_path)], "existing directory"),
        (["--history", str(_history(tmp_path / "empty.npz", 0)), "--out",
          str(tmp_path / "a.mp4")], "at least one sample"),
        (["--history", str(_history(tmp_path / "short.npz", box_quat=np.zeros((3, 4)))),
          "--out", str(tmp_path / "a.mp4")], "'box_quat'"),
    ]
    for extra, fragment in cases:
        proc = _render([*base, *extra])
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (extra, proc.stderr[-1500:])
        assert fragment in lines[0], (extra, lines[0])


# --- scenario files ----------------------------------------------------------------------------

@pytest.mark.parametrize(("section", "key", "value", "fragment"), [
    ("terrain", "resolution_m", 1e-320, "too large"),
    ("terrain", "size_m", 1e308, "too large"),
    ("traversability", "patch_half_width", 100000, "larger than"),
    ("limits", "max_time_s", 1e9, "control steps"),
    ("simulation", "settle_s", 1e7, "settle_s"),
    ("simulation", "timestep_s", 1e-7, "physics steps per control step"),
])
def test_scenario_value_beyond_what_runs(write_scenario, flat_doc, tmp_path, capsys,  # noqa: ANN001
                                         section: str, key: str, value: float,
                                         fragment: str) -> None:
    flat_doc.setdefault(section, {})[key] = value
    path = write_scenario(flat_doc)
    _one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--physics", "kinematic", "--no-figures", "--out",
                                         str(tmp_path / "e")]), fragment)


def test_huge_elevations_are_rejected(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: ANN001
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [13.0, 13.0], "radius": 2.0, "height_m": 1e300}]
    _one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out",
                                    str(tmp_path / "m")]), "elevations beyond")
    z = np.zeros((40, 40))
    z[20, 20] = 1e308
    np.save(tmp_path / "z.npy", z)
    doc = {**flat_doc, "terrain": {"source": "file", "path": "z.npy", "resolution_m": 0.5}}
    doc["team"] = {"initial": [[2, 4], [4, 4], [4, 2], [2, 2]],
                   "target": [[17, 17], [17, 15], [15, 15], [15, 17]]}
    _one_line(capsys, map_cli.main([str(write_scenario(doc)), "--out", str(tmp_path / "n")]),
              "elevations beyond")


# --- DEMs --------------------------------------------------------------------------------------

def _geotiff(path: Path, data: np.ndarray, transform: Any, crs: str | None) -> Path:
    import rasterio

    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0],
                       count=1, dtype=data.dtype, crs=crs, transform=transform) as ds:
        ds.write(data, 1)
    return path


def test_truncated_dem(tmp_path: Path) -> None:
    cut = tmp_path / "cut.tif"
    cut.write_bytes(MOLA_DEM.read_bytes()[:20_000])
    with pytest.raises(TerrainError, match="cannot read|not a readable raster"):
        load_dem(cut)


def test_complex_dem(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    path = _geotiff(tmp_path / "c.tif", np.ones((8, 8), dtype=np.complex64),
                    Affine(1.0, 0.0, 0.0, 0.0, -1.0, 8.0), "EPSG:32633")
    with pytest.raises(TerrainError, match="complex"):
        load_dem(path)


def test_dem_with_impossible_latitudes(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    data = np.ones((8, 8), dtype=np.float32)
    north = _geotiff(tmp_path / "n.tif", data, Affine(0.01, 0.0, 10.0, 0.0, -0.01, 200.0),
                     "EPSG:4326")
    with pytest.raises(TerrainError, match="latitudes"):
        load_dem(north)


# --- controller files --------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "fragment"), [
    ('{"type": "gfs", "genome": [0.5], "universes": {}}', "genome"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"type": "apf", "params": {"k_att": NaN}}', "finite"),
    ('{"type": "apf", "params": {"v_max": -4}}', "non-negative"),
    ('{"type": "apf", "params": {"k_att": 1' + "0" * 400 + "}}", "must be numbers"),
], ids=["short-genome", "deep-nesting", "apf-nan", "apf-negative", "apf-huge-int"])
def test_bad_controller_values(write_scenario, flat_doc, tmp_path, capsys, text: str,  # noqa: ANN001
                               fragment: str) -> None:
    bad = tmp_path / "c.json"
    bad.write_text(text)
    _one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), fragment)


@pytest.mark.parametrize(("universe", "genome_gene"), [
    ("NaN", 0.5), ("1e400", 0.5), ("2.0", int("1" + "0" * 400))],
    ids=["nan-universe", "infinite-universe", "huge-int-gene"])
def test_bad_gfs_numbers(write_scenario, flat_doc, tmp_path, capsys, universe: str,  # noqa: ANN001
                         genome_gene: float) -> None:
    doc = json.loads((Path(__file__).parents[1] / "models" / "controller.json").read_text())
    doc["genome"][0] = genome_gene
    text = json.dumps(doc).replace('"target_distance_m": ' + json.dumps(
        doc["universes"]["target_distance_m"]), f'"target_distance_m": {universe}')
    bad = tmp_path / "c.json"
    bad.write_text(text)
    _one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), str(bad))


# --- resuming ----------------------------------------------------------------------------------

def _train(small: Path, out: Path, *extra: str) -> int:
    return train_cli.main(["--scenarios", str(small), "--physics", "kinematic", "--population",
                           "6", "--generations", "2", "--seed", "4", "--out", str(out), *extra])


def test_resume_with_a_damaged_checkpoint_prints_only_the_error(write_scenario, flat_doc,  # noqa: ANN001
                                                                 tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert _train(write_scenario(flat_doc), out) == 0
    for damage in (b"\x00garbage", pickle.dumps([1, 2, 3])):
        (out / "checkpoint.pkl").write_bytes(damage)
        capsys.readouterr()
        _one_line(capsys, train_cli.main(["--resume", str(out)]), "checkpoint")


def test_resume_before_the_first_checkpoint_starts_the_run_it_was(write_scenario, flat_doc,  # noqa: ANN001
                                                                  tmp_path) -> None:
    """A run killed before its first checkpoint restarts from its own first generation (the
    expert-seeded one), not from a random one."""
    small = write_scenario(flat_doc)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _train(small, whole) == 0
    assert _train(small, cut) == 0
    (cut / "checkpoint.pkl").unlink()
    (cut / "controller.json").unlink()
    assert train_cli.main(["--resume", str(cut)]) == 0
    genome = [json.loads((d / "controller.json").read_text())["genome"] for d in (whole, cut)]
    assert genome[0] == genome[1]
