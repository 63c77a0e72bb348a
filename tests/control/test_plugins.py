"""Bring-your-own controller: factories named on the command line, and the shipped example."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from testbed import benchmark as benchmark_cli
from testbed import evaluate as evaluate_cli
from testbed.control.apf import APFController
from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.plugins import BUILTIN, absolute, is_factory, source_file

from _support import REPO, one_line

EXAMPLE = REPO / "examples" / "pure_pursuit.py"


def test_the_built_in_names_resolve_through_their_factories() -> None:
    assert load_controller("apf")[0] == APFController()
    reactive = load_controller("gfs-reactive")[0]
    assert np.array_equal(reactive.genomes, load_controller(reactive_controller_path())[0].genomes)
    assert load_controller("gfs-guided")[0].name == "gfs-guided"
    assert set(BUILTIN) == {"apf", "gfs-reactive", "gfs-guided"}


def test_a_factory_by_module_path_and_by_file() -> None:
    ctrl, source = load_controller("testbed.control.apf:APFController")
    assert ctrl == APFController() and source == "testbed.control.apf:APFController"
    pursuit, _ = load_controller(f"{EXAMPLE}:make")
    assert pursuit.name == "pure-pursuit" and pursuit.lookahead_m == 2.0


def test_a_module_that_fails_on_import_is_one_error(tmp_path, monkeypatch) -> None:
    from testbed.errors import ControllerFileError

    (tmp_path / "broken_mod_xyz.py").write_text("raise RuntimeError('no gpu')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ControllerFileError, match="failed to load .RuntimeError: no gpu"):
        load_controller("broken_mod_xyz:make")


@pytest.mark.parametrize(("text", "factory"), [
    ("a.b:make", True), ("examples/x.py:make", True), ("models/c.json", False),
    ("guided:models/c.json", False), ("apf", False), ("a:b:c", False), ("x.py:1st", False),
])
def test_which_arguments_name_a_factory(text: str, factory: bool) -> None:
    assert is_factory(text) is factory


def test_a_factory_file_is_made_absolute_and_traced(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(REPO)
    assert absolute("examples/pure_pursuit.py:make") == f"{EXAMPLE}:make"
    assert absolute("testbed.control.apf:APFController") == "testbed.control.apf:APFController"
    assert source_file("examples/pure_pursuit.py:make") == EXAMPLE.relative_to(REPO)
    assert source_file("testbed.control.apf:APF").name == "apf.py"
    assert source_file("no_such_module_xyz:make") is None


@pytest.mark.parametrize(("body", "spec", "fragment"), [
    (None, "no_such_module_xyz:make", "cannot import 'no_such_module_xyz'"),
    (None, "missing.py:make", "no such Python file"),
    ("x = 1\n", "{f}:make", "has no callable 'make'"),
    ("def make(:\n", "{f}:make", "failed to load (SyntaxError"),
    ("def make():\n    raise RuntimeError('no map')\n", "{f}:make",
     "the factory failed (RuntimeError: no map)"),
    ("def make():\n    return 3\n", "{f}:make", "has no 'name'"),
    ("class C:\n    name = 'c'\ndef make():\n    return C()\n", "{f}:make", "not callable"),
], ids=["no-module", "no-file", "no-factory", "syntax-error", "factory-raises", "no-name",
        "not-callable"])
def test_a_bad_factory_is_one_line(write_scenario, flat_doc, tmp_path, capsys, body, spec,
                                   fragment) -> None:
    f = tmp_path / "mine.py"
    if body is not None:
        f.write_text(body)
    one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", spec.format(f=f), "--physics",
                                         "kinematic", "--out", str(tmp_path / "e")]), fragment)


def test_the_example_controller_runs_in_the_benchmark(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(REPO)  # the README's relative path, as a user types it
    out = tmp_path / "b"
    assert benchmark_cli.main(["--maps", "2", "--controller",
                               "pursuit=examples/pure_pursuit.py:make", "--out", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    mine = [r for r in rows if r["controller"] == "pursuit"]
    assert len(mine) == 2 and all(r["reached"] for r in mine)  # it delivers on both maps
    assert all(1.0 < r["ratio_to_planner"] < 1.2 for r in mine)
    doc = json.loads((out / "benchmark.json").read_text())
    want = hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    assert doc["provenance"]["controller_sha256"]["pursuit"] == want


def test_a_run_traces_each_controller_to_its_file(monkeypatch) -> None:
    from testbed._repo import models_dir
    from testbed.control.files import source_file

    monkeypatch.chdir(REPO)
    assert source_file("gfs-reactive") == models_dir() / "controller.json"
    assert source_file("gfs-guided") == models_dir() / "controller_guided.json"
    assert source_file("apf") is None
    assert source_file("examples/pure_pursuit.py:make") == EXAMPLE.relative_to(REPO)
    assert source_file("models/controller.json").name == "controller.json"
    assert source_file("nowhere.json") is None
