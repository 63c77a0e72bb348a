"""python -m testbed.train: bad options and damaged or edited runs give one line, exit status 2."""

from __future__ import annotations

import json
import os
import pickle
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from testbed import train as train_cli
from testbed.scenario.dump import to_toml

from _support import FLAT, one_line


@pytest.mark.parametrize(("option", "value", "fragment"), [
    ("--population", "0", "at least 2"), ("--population", "-3", "at least 2"),
    ("--generations", "-1", "at least 0"), ("--stall", "0", "at least 1"),
    ("--seed", "-1", "at least 0"), ("--seed", "abc", "not an integer"),
    ("--chunk-size", "0", "at least 1"), ("--workers", "0", "at least 1"),
])
def test_bad_training_option(tmp_path, capsys, option: str, value: str, fragment: str) -> None:
    with pytest.raises(SystemExit) as exc:
        train_cli.main([option, value, "--out", str(tmp_path / "run")])
    one_line(capsys, exc.value.code, option, fragment)
    assert not (tmp_path / "run").exists()


def test_zero_generations_trains_none(tmp_path, write_scenario, flat_doc) -> None:
    """--generations 0 evaluates the first generation only (it used to mean the default)."""
    path = write_scenario(flat_doc)
    assert train_cli.main(["--mode", "reactive", "--scenarios", str(path), "--physics",
                           "kinematic", "--population", "4", "--generations", "0", "--out",
                           str(tmp_path / "r")]) == 0
    doc = json.loads((tmp_path / "r" / "controller.json").read_text())
    assert doc["training"]["ga"]["generations"] == 0
    assert doc["training"]["generations_run"] <= 1


def _train(small: Path, out: Path, *extra: str) -> int:
    return train_cli.main(["--mode", "reactive", "--scenarios", str(small), "--physics",
                           "kinematic", "--population", "6", "--generations", "2", "--seed", "4",
                           "--out", str(out), *extra])


def test_resume_with_a_damaged_checkpoint_prints_only_the_error(write_scenario, flat_doc,
                                                                 tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert _train(write_scenario(flat_doc), out) == 0
    for damage in (b"\x00garbage", pickle.dumps([1, 2, 3])):
        (out / "checkpoint.pkl").write_bytes(damage)
        capsys.readouterr()
        one_line(capsys, train_cli.main(["--resume", str(out)]), "checkpoint")


class _RunsCode:
    """A pickle that runs a command when loaded."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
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
def test_resume_with_wrong_checkpoint_values_prints_only_the_error(
        small_run, tmp_path, capsys, key: str, value: Any) -> None:
    out = _copy_of(small_run, tmp_path)
    ckpt = out / "checkpoint.pkl"
    ckpt.write_bytes(_edited_checkpoint(ckpt.read_bytes(), key, value))
    capsys.readouterr()
    one_line(capsys, train_cli.main(["--resume", str(out)]), "checkpoint")


def test_a_checkpoint_cannot_run_code(small_run, tmp_path, capsys) -> None:
    out = _copy_of(small_run, tmp_path)
    marker = tmp_path / "ran"
    ckpt = out / "checkpoint.pkl"
    ckpt.write_bytes(_edited_checkpoint(ckpt.read_bytes(), "stall", _RunsCode(marker)))
    pickle.loads(pickle.dumps(_RunsCode(tmp_path / "control")))  # the payload does run
    assert (tmp_path / "control").exists()
    capsys.readouterr()
    one_line(capsys, train_cli.main(["--resume", str(out)]), "posix.system is not allowed")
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
def test_resume_with_edited_run_settings_prints_only_the_error(
        small_run, tmp_path, capsys, edit: Any, fragment: str) -> None:
    out = _copy_of(small_run, tmp_path)
    doc = json.loads((out / "run.json").read_text())
    edit(doc)
    (out / "run.json").write_text(json.dumps(doc))
    capsys.readouterr()
    one_line(capsys, train_cli.main(["--resume", str(out), "--generations", "3"]), fragment)


def test_resume_before_the_first_checkpoint_starts_the_run_it_was(write_scenario, flat_doc,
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


def test_training_inputs_are_checked_before_the_run_is_recorded(write_scenario, flat_doc,
                                                                tmp_path, capsys) -> None:
    good = write_scenario(flat_doc)
    flat_doc["team"]["initial"] = [[-3, 6], [-1, 6], [-1, 4], [-3, 4]]
    bad = write_scenario(flat_doc, "off_the_map.toml")
    out = tmp_path / "run"
    one_line(capsys, _train(bad, out), "off_the_map.toml")
    assert not (out / "run.json").exists()
    assert _train(good, out) == 0  # the directory is still free for a new run
    capsys.readouterr()
    one_line(capsys, train_cli.main(["--scenarios", str(good), "--physics", "kinematic",
                                      "--penalty", "energy_per_kj=1", "--out",
                                      str(tmp_path / "energy")]), "energy_per_kj", "mujoco")
