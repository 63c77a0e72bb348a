"""A warm start: the first generation seeded with a trained controller file's genome."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from testbed import train as train_cli
from testbed.control.files import controller_dict
from testbed.control.genome import N_GENES, Universes, expert_genome, initial_population
from testbed.training import run as run_module


def _genome() -> np.ndarray:
    """A genome unlike the expert's, so a start that fell back to the expert shows."""
    return np.random.default_rng(11).random(N_GENES)


def _file(tmp_path: Path, genome: np.ndarray, universes: Universes | None = None) -> Path:
    path = tmp_path / "start.json"
    path.write_text(json.dumps(controller_dict(genome, universes or Universes(), {})))
    return path


def _cli(small: Path, out: Path, *extra: str) -> int:
    return train_cli.main(["--mode", "reactive", "--scenarios", str(small), "--physics",
                           "kinematic", "--population", "8", "--generations", "2", "--seed", "4",
                           "--out", str(out), *extra])


def test_the_first_generation_starts_from_the_given_genome() -> None:
    start = _genome()
    pop = initial_population(8, seed=3, start=start)
    expert = initial_population(8, seed=3)
    np.testing.assert_array_equal(pop[0], start)
    # the perturbed share (2 of 8) lies near the start, not near the expert
    assert np.abs(pop[1:3] - start).mean() < 0.1 < np.abs(pop[1:3] - expert_genome()).mean()
    np.testing.assert_array_equal(pop[3:], expert[3:])  # the random rest is the same stream
    with pytest.raises(ValueError, match="numbers in"):
        initial_population(8, seed=3, start=np.full(N_GENES, 1.5))


def test_the_cli_seeds_the_ga_with_the_files_genome(small: Path, tmp_path: Path,
                                                    monkeypatch) -> None:
    seen: list[np.ndarray] = []
    real = run_module.run_ga

    def spy(*args, initial_population, **kwargs):
        seen.append(initial_population)
        return real(*args, initial_population=initial_population, **kwargs)

    monkeypatch.setattr(run_module, "run_ga", spy)
    start = _genome()
    out = tmp_path / "run"
    assert _cli(small, out, "--init-from", str(_file(tmp_path, start))) == 0
    np.testing.assert_array_equal(seen[0][0], start)
    settings = json.loads((out / "run.json").read_text())["settings"]
    assert settings["init"] == "file" and settings["init_genome"] == list(start)
    training = json.loads((out / "controller.json").read_text())["training"]
    assert training["init"] == "file" and training["init_genome"] == list(start)


def test_a_warm_start_is_at_least_as_fit_as_its_genome(small: Path, tmp_path: Path) -> None:
    """Elitism keeps the start: a run from a trained genome never ends worse than it."""
    first = tmp_path / "first"
    assert _cli(small, first) == 0
    doc = json.loads((first / "controller.json").read_text())
    second = tmp_path / "second"
    assert train_cli.main(["--mode", "reactive", "--scenarios", str(small), "--physics",
                           "kinematic", "--population", "4", "--generations", "1", "--seed",
                           "9", "--init-from", str(first / "controller.json"), "--out",
                           str(second)]) == 0
    after = json.loads((second / "controller.json").read_text())
    assert after["fitness"] <= doc["fitness"]


def test_a_resumed_warm_start_keeps_its_genome(small: Path, tmp_path: Path, capsys) -> None:
    start = _genome()
    out = tmp_path / "run"
    assert _cli(small, out, "--init-from", str(_file(tmp_path, start))) == 0
    assert train_cli.main(["--resume", str(out), "--init-from", "gfs-guided"]) == 2
    assert "--init-from cannot change a run being resumed" in capsys.readouterr().err
    assert train_cli.main(["--resume", str(out), "--generations", "3"]) == 0
    training = json.loads((out / "controller.json").read_text())["training"]
    assert training["init"] == "file" and training["init_genome"] == list(start)
    # a damaged record of it is a corrupt run, in one line
    path = out / "run.json"
    doc = json.loads(path.read_text())
    doc["settings"]["init_genome"] = [2.0] * N_GENES
    path.write_text(json.dumps(doc))
    capsys.readouterr()
    assert train_cli.main(["--resume", str(out), "--generations", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "init_genome" in err[0]


@pytest.mark.parametrize("make, message", [
    (lambda tmp: ["--init", "random", "--init-from", str(_file(tmp, _genome()))],
     "give one"),
    (lambda tmp: ["--init-from", str(tmp / "missing.json")], "missing.json"),
    (lambda tmp: ["--init-from", "apf"], "not a fuzzy controller"),
    (lambda tmp: ["--init-from", str(_file(tmp, _genome(), Universes(target_distance_m=30.0)))],
     "universes"),
])
def test_a_bad_warm_start_is_one_line_error(small: Path, tmp_path: Path, capsys, make,
                                            message: str) -> None:
    out = tmp_path / "run"
    assert _cli(small, out, *make(tmp_path)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (out / "run.json").exists()
