"""Bad input to every CLI gives one line on stderr and exit status 2, before any long work."""

from __future__ import annotations

import json
import os
import pickle
import shutil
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
from testbed.scenario_toml import to_toml
from testbed.terrain import check_elevation, load_dem

from conftest import FLAT, MOLA_DEM, save_history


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


@pytest.mark.parametrize("main", [evaluate_cli.main, map_cli.main, sweep_cli.main, train_cli.main])
def test_an_empty_output_path_is_refused(tmp_path, capsys, monkeypatch, main) -> None:  # noqa: ANN001
    """--out "" would write into the current directory."""
    monkeypatch.chdir(tmp_path)
    argv = ["--out", ""] if main is not map_cli.main else ["x.toml", "--out", ""]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _one_line(capsys, exc.value.code, "--out", "not a path")
    assert not any(tmp_path.iterdir())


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


def test_dem_units_are_read_from_the_crs_and_the_band(tmp_path: Path) -> None:
    """Feet, grads and km are converted; the same ground in other units gives the same map."""
    import rasterio
    from rasterio.transform import Affine

    data = np.arange(64, dtype=np.float32).reshape(8, 8)
    feet = 'LOCAL_CS["local",UNIT["US survey foot",0.304800609601219]]'
    m = load_dem(_geotiff(tmp_path / "ft.tif", data, Affine(2.0, 0, 0, 0, -2.0, 16.0), feet))
    assert m.dx == pytest.approx(2.0 * 1200 / 3937, rel=1e-12)
    degrees = 'GEOGCS["d",DATUM["d",SPHEROID["s",3396190,0]],PRIMEM["p",0],UNIT["degree",' \
              '0.0174532925199433]]'
    grads = degrees.replace('UNIT["degree",0.0174532925199433]', 'UNIT["grad",0.015707963267949]')
    deg = load_dem(_geotiff(tmp_path / "deg.tif", data, Affine(0.01, 0, 10, 0, -0.01, 20), degrees))
    g = 1 / 0.9  # grads per degree
    grd = load_dem(_geotiff(tmp_path / "grad.tif", data,
                            Affine(0.01 * g, 0, 10 * g, 0, -0.01 * g, 20 * g), grads))
    assert (grd.dx, grd.dy) == pytest.approx((deg.dx, deg.dy), rel=1e-9)
    assert deg.dy == pytest.approx(3396190 * np.radians(0.01), rel=1e-12)
    with rasterio.open(tmp_path / "ft.tif", "r+") as ds:
        ds.units = ["km"]
    assert np.nanmax(load_dem(tmp_path / "ft.tif").elevation) == pytest.approx(63_000.0)
    with rasterio.open(tmp_path / "ft.tif", "r+") as ds:
        ds.units = ["furlong"]
    with pytest.raises(TerrainError, match="furlong"):
        load_dem(tmp_path / "ft.tif")
    geocentric = _geotiff(tmp_path / "xyz.tif", data, Affine(1, 0, 0, 0, -1, 8), "EPSG:4978")
    with pytest.raises(TerrainError, match="neither geographic, projected nor local"):
        load_dem(geocentric)


def test_a_dem_too_large_is_refused_before_it_is_read(tmp_path: Path) -> None:
    import rasterio
    from rasterio.transform import Affine

    path = tmp_path / "big.tif"
    with rasterio.open(path, "w", driver="GTiff", width=6000, height=5000, count=1, dtype="uint8",
                       crs="EPSG:32633", transform=Affine(1, 0, 5e5, 0, -1, 4e6), tiled=True,
                       compress="deflate", sparse_ok=True):
        pass  # no block written: a few kB on disk, 30M cells
    with pytest.raises(TerrainError, match="30,000,000 cells is too large"):
        load_dem(path)
    assert load_dem(path, window=(0, 0, 100, 100)).elevation.shape == (100, 100)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # writing it
def test_a_raster_without_georeferencing_is_one_line(write_scenario, flat_doc, tmp_path,  # noqa: ANN001
                                                     capsys) -> None:
    import rasterio

    plain = tmp_path / "plain.tif"
    with rasterio.open(plain, "w", driver="GTiff", width=40, height=40, count=1,
                       dtype="uint8") as ds:
        ds.write(np.zeros((40, 40), dtype=np.uint8), 1)
    flat_doc["terrain"] = {"source": "dem", "path": str(plain)}
    _one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out", str(tmp_path / "m")]),
              "no geotransform")


@pytest.mark.parametrize("source", ["dem", "file"])
def test_terrain_paths_that_cannot_be_resolved(write_scenario, flat_doc, tmp_path, capsys,  # noqa: ANN001
                                               source: str) -> None:
    (tmp_path / "loop_a").symlink_to(tmp_path / "loop_b")
    (tmp_path / "loop_b").symlink_to(tmp_path / "loop_a")
    for path, fragment in (("a\0b.tif", "must be a file path"), ("", "must be a file path"),
                           (str(tmp_path / "loop_a"), "loop_a")):
        flat_doc["terrain"] = {"source": source, "path": path}
        if source == "file":
            flat_doc["terrain"]["resolution_m"] = 0.5
        capsys.readouterr()
        _one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out",
                                        str(tmp_path / "m")]), fragment)


@pytest.mark.parametrize("name", ["../escape", "/tmp/abs", "a/b", "a\\b", ".", "..", "a\0b",
                                  "tab\there", "x" * 101, "pipe|name"])
def test_scenario_names_must_be_folder_names(write_scenario, flat_doc, tmp_path, capsys,  # noqa: ANN001
                                             name: str) -> None:
    """A name names an output folder, so it may not leave --out or break a file name."""
    flat_doc["name"] = name
    other = write_scenario({**flat_doc, "name": "other"})
    out = tmp_path / "nested" / "out"
    _one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--scenario", str(other), "--physics", "kinematic",
                                         "--out", str(out)]), "name")
    assert not out.exists() and not any((tmp_path / "nested").glob("*"))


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
    ('{"type": "apf", "params": {"v_max": -4}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": 1' + "0" * 400 + "}}", "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": "5"}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": true}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"influence_m": 0.8}}', "must exceed 'margin_m'"),
    ('{"type": "apf", "params": {"influence_m": 0.5}}', "must exceed 'margin_m'"),
    ('{"type": "apf", "params": {"goal_radius_m": 0}}', "goal_radius_m"),
], ids=["short-genome", "deep-nesting", "apf-nan", "apf-negative", "apf-huge-int", "apf-string",
        "apf-bool", "apf-influence-at-the-default-margin", "apf-influence-under-it",
        "apf-zero-goal-radius"])
def test_bad_controller_values(write_scenario, flat_doc, tmp_path, capsys, text: str,  # noqa: ANN001
                               fragment: str) -> None:
    bad = tmp_path / "c.json"
    bad.write_text(text)
    _one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), fragment)


def test_unusual_but_valid_controller_files(tmp_path) -> None:  # noqa: ANN001
    from testbed.controller import APFController
    from testbed.controllers import load_controller

    apf = tmp_path / "apf.json"
    apf.write_text('{"type": "apf", "params": {"margin_m": 2, "k_att": 1}}')
    assert load_controller(str(apf))[0] == APFController(margin_m=2.0, k_att=1.0)
    shipped = Path(__file__).parents[1] / "models" / "controller.json"
    bom = tmp_path / "bom.json"  # written by an editor that adds a byte-order mark
    bom.write_bytes(b"\xef\xbb\xbf" + shipped.read_bytes())
    assert np.array_equal(load_controller(str(bom))[0].genomes,
                          load_controller(str(shipped))[0].genomes)


@pytest.mark.parametrize(("universe", "genome_gene"), [
    ("NaN", 0.5), ("1e400", 0.5), ("2.0", int("1" + "0" * 400)), ('"5"', 0.5), ("true", 0.5),
    ("1e300", 0.5), ("0", 0.5), ("-3", 0.5)],
    ids=["nan-universe", "infinite-universe", "huge-int-gene", "string-universe",
         "bool-universe", "huge-universe", "zero-universe", "negative-universe"])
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


class _RunsCode:
    """A pickle that runs a command when loaded."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:  # noqa: ANN001
    """A finished tiny training run (copy it before damaging it)."""
    base = tmp_path_factory.mktemp("small_run")
    (base / "flat.toml").write_text(to_toml(FLAT), encoding="utf-8")
    assert _train(base / "flat.toml", base / "run") == 0
    return base / "run"


def _copy_of(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "run"))


def _edited_checkpoint(original: bytes, key: str, value: Any) -> bytes:
    payload = pickle.loads(original)
    payload[key] = value(payload[key]) if callable(value) else value
    return pickle.dumps(payload)


@pytest.mark.parametrize(("key", "value"), [
    ("best_evaluation", None),
    ("evaluations", lambda e: [1.0] * len(e)),
    ("history", [1, 2]),
    ("population", lambda p: np.where(np.arange(p.size).reshape(p.shape) == 0, np.nan, p)),
    ("population", lambda p: p * 5.0),
    ("random_state", None),
    ("mutation_step", float("nan")),
    ("best_genome", [0.5]),
    ("generation", -5),
    ("stall", -100),
    ("n_genes", "74"),
    ("numpy_bit_generator", "seed"),
], ids=["best-evaluation", "evaluations", "history", "nan-gene", "gene-over-1", "random-state",
        "nan-step", "short-best-genome", "negative-generation", "negative-stall",
        "n-genes-string", "bit-generator"])
def test_resume_with_wrong_checkpoint_values_prints_only_the_error(  # noqa: ANN001
        small_run, tmp_path, capsys, key: str, value: Any) -> None:
    out = _copy_of(small_run, tmp_path)
    ckpt = out / "checkpoint.pkl"
    ckpt.write_bytes(_edited_checkpoint(ckpt.read_bytes(), key, value))
    capsys.readouterr()
    _one_line(capsys, train_cli.main(["--resume", str(out)]), "checkpoint")


def test_a_checkpoint_cannot_run_code(small_run, tmp_path, capsys) -> None:  # noqa: ANN001
    out = _copy_of(small_run, tmp_path)
    marker = tmp_path / "ran"
    ckpt = out / "checkpoint.pkl"
    ckpt.write_bytes(_edited_checkpoint(ckpt.read_bytes(), "stall", _RunsCode(marker)))
    pickle.loads(pickle.dumps(_RunsCode(tmp_path / "control")))  # the payload does run
    assert (tmp_path / "control").exists()
    capsys.readouterr()
    _one_line(capsys, train_cli.main(["--resume", str(out)]), "posix.system is not allowed")
    assert not marker.exists()


@pytest.mark.parametrize(("edit", "fragment"), [
    (lambda d: d["settings"].update(physics="bogus"), "physics"),
    (lambda d: d["settings"].update(physics=None), "physics"),
    (lambda d: d["settings"].update(init="bogus"), "init"),
    (lambda d: d["settings"].update(scenarios=[], scenario_sha256=[]), "no scenarios"),
    (lambda d: d["settings"].update(scenario_sha256=5), "scenario_sha256"),
    (lambda d: d["settings"].update(scenario_sha256=["x", "y"]), "scenario_sha256"),
    (lambda d: d["settings"]["penalties"].update(collision="abc"), "collision"),
    (lambda d: d["settings"]["penalties"].update(tolerance=-5), "tolerance"),
    (lambda d: d["ga"].update(chunk_size=2.5), "chunk_size"),
    (lambda d: d.update(settings=[]), "corrupt run settings"),
], ids=["physics", "physics-null", "init", "no-scenarios", "hash-not-a-list", "hash-count",
        "penalty-string", "penalty-negative", "chunk-size-float", "settings-list"])
def test_resume_with_edited_run_settings_prints_only_the_error(  # noqa: ANN001
        small_run, tmp_path, capsys, edit: Any, fragment: str) -> None:
    out = _copy_of(small_run, tmp_path)
    doc = json.loads((out / "run.json").read_text())
    edit(doc)
    (out / "run.json").write_text(json.dumps(doc))
    capsys.readouterr()
    _one_line(capsys, train_cli.main(["--resume", str(out), "--generations", "3"]), fragment)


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


# --- scripts -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("script", "args", "fragment"), [
    ("design_map.py", ["--scenarios", "nope"], "not found"),
    ("design_map.py", ["--seeds", "a", "b"], "--seeds"),
    ("design_map.py", ["--hurst", "2"], "--hurst"),
    ("design_map.py", ["--relief", "-1"], "--relief"),
    ("design_map.py", ["--optimal-share", "3"], "--optimal-share"),
    ("design_map.py", ["--seeds", "5", "2"], "empty range"),
    ("design_map.py", ["--clearance", "-1"], "--clearance"),
    ("clearance_profile.py", ["--clearance", "-1"], "--clearance"),
], ids=["missing-scenario", "seed-text", "hurst", "relief", "share", "seed-range",
        "design-clearance", "clearance"])
def test_scripts_refuse_bad_input_in_one_line(tmp_path, script: str, args: list[str],  # noqa: ANN001
                                              fragment: str) -> None:
    repo = Path(__file__).resolve().parents[1]
    run = subprocess.run([sys.executable, str(repo / "scripts" / script), *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    err = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(err) == 1 and fragment in err[0], run.stderr


def test_design_map_refuses_a_scenario_the_paper_has_no_ratio_for(write_scenario, flat_doc,  # noqa: ANN001
                                                                  tmp_path) -> None:
    repo = Path(__file__).resolve().parents[1]
    run = subprocess.run([sys.executable, str(repo / "scripts" / "design_map.py"), "--scenarios",
                          str(write_scenario(flat_doc))], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and "not one of the paper's scenarios" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


# --- second audit ------------------------------------------------------------------------------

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
def test_npy_maps_are_checked_from_their_header(write_scenario, flat_doc, tmp_path, capsys,  # noqa: ANN001
                                                make: Any, fragment: str) -> None:
    make(tmp_path / "z.npy")
    flat_doc["terrain"] = {"source": "file", "path": "z.npy", "resolution_m": 0.5}
    path = write_scenario(flat_doc)
    _one_line(capsys, map_cli.main([str(path), "--out", str(tmp_path / "m")]), fragment,
              "z.npy")


def test_world_errors_name_the_scenario_file(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: ANN001
    good = write_scenario(flat_doc)
    flat_doc["team"]["initial"] = [[-3, 6], [-1, 6], [-1, 4], [-3, 4]]
    bad = write_scenario(flat_doc, "off_the_map.toml")
    _one_line(capsys, evaluate_cli.main(["--scenario", str(good), "--scenario", str(bad),
                                         "--physics", "kinematic", "--out", str(tmp_path / "e")]),
              "off_the_map.toml: ", "outside the map")


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # writing it
def test_cells_too_large_and_dems_without_a_geotransform(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    data = np.zeros((8, 8), dtype=np.float32)
    huge = _geotiff(tmp_path / "huge.tif", data, Affine(1e300, 0, 0, 0, -1e300, 0), "EPSG:32633")
    with pytest.raises(TerrainError, match="cell size .* is not usable"):
        check_elevation(load_dem(huge), "huge.tif")
    bare = _geotiff(tmp_path / "bare.tif", data, Affine.identity(), "EPSG:32633")
    with pytest.raises(TerrainError, match="no geotransform"):
        load_dem(bare)


def test_training_inputs_are_checked_before_the_run_is_recorded(write_scenario, flat_doc,  # noqa: ANN001
                                                                tmp_path, capsys) -> None:
    good = write_scenario(flat_doc)
    flat_doc["team"]["initial"] = [[-3, 6], [-1, 6], [-1, 4], [-3, 4]]
    bad = write_scenario(flat_doc, "off_the_map.toml")
    out = tmp_path / "run"
    _one_line(capsys, _train(bad, out), "off_the_map.toml")
    assert not (out / "run.json").exists()
    assert _train(good, out) == 0  # the directory is still free for a new run
    capsys.readouterr()
    _one_line(capsys, train_cli.main(["--scenarios", str(good), "--physics", "kinematic",
                                      "--penalty", "energy_per_kj=1", "--out",
                                      str(tmp_path / "energy")]), "energy_per_kj", "mujoco")


def test_a_model_mujoco_refuses_is_one_line(write_scenario, flat_doc, tmp_path, capsys) -> None:  # noqa: ANN001
    flat_doc["object"] = {"clearance_m": 1e-9}  # the struts collapse to a point
    path = write_scenario(flat_doc)
    _one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--no-figures", "--out", str(tmp_path / "e")]),
              "MuJoCo cannot build this scenario's model", path.name)
    _one_line(capsys, train_cli.main(["--scenarios", str(path), "--population", "4",
                                      "--generations", "0", "--out", str(tmp_path / "t")]),
              "MuJoCo cannot build")
    assert not (tmp_path / "t" / "run.json").exists()


def test_unstable_physics_prints_nothing(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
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
