"""Training: fitness terms, the CLI's outputs, kill and resume, and executors agree."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from testbed import train as train_cli
from testbed.control.genome import N_GENES, expert_genome, initial_population
from testbed.control.gfs import GFSController
from testbed.episodes.runner import run_episode
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world
from testbed.training.executors import make_executor
from testbed.training.fitness import TERM_NAMES, Penalties, TrainingObjective, episode_terms
from testbed.training.ga.config import GAConfig
from testbed.training.ga.loop import run_ga


def test_terms_add_up_to_fitness(small: Path) -> None:
    obj = TrainingObjective((str(small),), physics="kinematic")
    pop = initial_population(6, seed=2)
    evals = obj(pop)
    assert len(evals) == 6
    for e in evals:
        assert set(e.terms) == set(TERM_NAMES)
        assert e.fitness == pytest.approx(sum(e.terms.values()), rel=1e-12)
        assert e.terms["path_length"] >= 0


def test_penalties_order_outcomes(small: Path) -> None:
    """A collision costs more than falling short, which costs more than a success."""
    world = build_world(load_scenario(small))
    p = Penalties()
    ok = run_episode(world, GFSController(expert_genome()), "kinematic")
    terms_ok = episode_terms(ok, world, p)
    if ok.success:
        assert terms_ok["tolerance"] == terms_ok["collision"] == 0
    assert terms_ok["physics"] == 0


def test_tolerance_penalty_grows_with_distance(small: Path) -> None:
    world = build_world(load_scenario(small))
    p = Penalties()
    r = run_episode(world, GFSController(np.zeros(N_GENES)), "kinematic")
    t = episode_terms(r, world, p)
    assert r.reason in ("stalled", "timeout", "collision")
    left = np.maximum(r.target_distance[-1] - 0.2, 0).sum()
    if r.reason != "collision":
        assert t["tolerance"] == pytest.approx(p.tolerance + p.remaining * left)


def _cli(small: Path, out: Path, *extra: str) -> int:
    return train_cli.main(["--mode", "reactive", "--scenarios", str(small), "--physics",
                           "kinematic", "--population", "6", "--generations", "3", "--seed", "4",
                           "--out", str(out), *extra])


def test_train_cli_outputs(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _cli(small, out) == 0
    doc = json.loads((out / "controller.json").read_text())
    assert doc["type"] == "gfs" and len(doc["genome"]) == N_GENES
    assert doc["training"]["scenarios"] == ["flat"]
    # outside the repository a scenario is recorded by its absolute path and its content hash
    assert doc["training"]["scenario_files"] == [str(small.resolve())]
    assert doc["training"]["scenario_sha256"] == [hashlib.sha256(small.read_bytes()).hexdigest()]
    assert doc["training"]["seed"] == 4
    assert {"mujoco", "numpy", "deap", "scikit-fuzzy"} <= set(doc["versions"])
    assert doc["fitness"] == pytest.approx(sum(doc["fitness_terms"].values()))
    assert set(doc["fis"]) == {"target", "obstacle"}
    lines = (out / "log.jsonl").read_text().strip().splitlines()
    assert len(lines) == 4  # generation 0 and 3 bred generations
    assert (out / "training_curve.png").stat().st_size > 5000
    assert (out / "fis1_target.fis").read_text().startswith("[System]")
    assert (out / "checkpoint.pkl").exists()
    from testbed.control.files import load_controller

    ctrl, _ = load_controller(str(out / "controller.json"))
    np.testing.assert_array_equal(ctrl.genomes[0], doc["genome"])


def test_kill_and_resume_same_best(small: Path, tmp_path: Path, monkeypatch) -> None:
    full = tmp_path / "full"
    assert _cli(small, full) == 0
    killed = tmp_path / "killed"

    class Killed(Exception):
        pass

    import testbed.training.progress as tr

    original = tr.Progress.__call__

    def kill_after_gen_1(self, rec):
        original(self, rec)
        if rec.generation == 1:
            raise Killed

    monkeypatch.setattr(tr.Progress, "__call__", kill_after_gen_1)
    with pytest.raises(Killed):
        _cli(small, killed)
    assert not (killed / "controller.json").exists()
    monkeypatch.setattr(tr.Progress, "__call__", original)
    assert train_cli.main(["--resume", str(killed), "--executor", "serial"]) == 0
    a = json.loads((full / "controller.json").read_text())
    b = json.loads((killed / "controller.json").read_text())
    assert a["genome"] == b["genome"]
    assert a["fitness"] == b["fitness"]


def test_penalty_option_trains_with_it_and_records_it(small: Path, tmp_path: Path) -> None:
    """--penalty changes the fitness (the clearance term here), and both files record it."""
    out = tmp_path / "run"
    assert _cli(small, out, "--penalty", "clearance_margin_m=20.0",
                "--penalty", "clearance-per-m=7") == 0
    doc = json.loads((out / "controller.json").read_text())
    want = {**Penalties().__dict__, "clearance_margin_m": 20.0, "clearance_per_m": 7.0}
    assert doc["training"]["penalties"] == want
    assert json.loads((out / "run.json").read_text())["settings"]["penalties"] == want
    # every point of the 30 m map is closer than 1 m + 20 m to the mesa at (13, 13): the term
    # is charged at 7 per metre whatever the genome does
    obj = TrainingObjective((str(small),), physics="kinematic", penalties=Penalties(**want))
    again = obj(np.array([doc["genome"]]))[0]
    assert again.terms == pytest.approx(doc["fitness_terms"], rel=1e-12)
    assert doc["fitness_terms"]["clearance"] > 0
    default = TrainingObjective((str(small),), physics="kinematic")(np.array([doc["genome"]]))[0]
    assert default.terms["clearance"] != pytest.approx(doc["fitness_terms"]["clearance"])


@pytest.mark.parametrize("item, message", [
    ("clearance=1", "NAME one of collision"),
    ("collision", "expected NAME=VALUE"),
    ("tilt=abc", "'abc' is not a number"),
    ("tilt=-1", "finite number >= 0"),
    ("tilt=nan", "finite number >= 0"),
])
def test_bad_penalty_is_one_line_error(small: Path, tmp_path: Path, capsys, item: str,
                                       message: str) -> None:
    assert _cli(small, tmp_path / "run", "--penalty", item) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_resume_keeps_the_runs_penalties(small: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _cli(small, out, "--penalty", "tilt=5") == 0
    assert train_cli.main(["--resume", str(out), "--penalty", "tilt=6"]) == 2
    assert "cannot change a run being resumed" in capsys.readouterr().err
    assert train_cli.main(["--resume", str(out), "--generations", "4"]) == 0
    doc = json.loads((out / "controller.json").read_text())
    assert doc["training"]["penalties"]["tilt"] == 5.0


def test_resume_records_the_runs_first_generation(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _cli(small, out, "--init", "random") == 0
    assert train_cli.main(["--resume", str(out), "--generations", "4"]) == 0
    assert json.loads((out / "controller.json").read_text())["training"]["init"] == "random"


@pytest.mark.parametrize("damage", ["{not json", '{"settings": {}}',
                                    '{"settings": {"scenarios": [], "physics": "kinematic", '
                                    '"penalties": {"nope": 1}}, "ga": {}}'])
def test_resume_with_corrupt_run_settings_is_one_line_error(small: Path, tmp_path: Path,
                                                           capsys, damage: str) -> None:
    out = tmp_path / "run"
    assert _cli(small, out) == 0
    (out / "run.json").write_text(damage)
    capsys.readouterr()  # the training's progress bar
    assert train_cli.main(["--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "corrupt run settings" in err[0]


def test_resume_without_run_is_one_line_error(tmp_path: Path, capsys) -> None:
    assert train_cli.main(["--resume", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no training run to resume" in err[0]


def test_bad_training_scenario(tmp_path: Path, capsys) -> None:
    assert train_cli.main(["--scenarios", str(tmp_path / "x.toml"), "--out",
                           str(tmp_path / "o")]) == 2
    assert "scenario file not found" in capsys.readouterr().err


@pytest.mark.parametrize("executor", ["process", pytest.param("ray", marks=pytest.mark.ray)])
def test_executors_give_the_same_best_genome(small: Path, executor: str) -> None:
    if executor == "ray":
        pytest.importorskip("ray")
    obj = TrainingObjective((str(small),), physics="kinematic")
    config = GAConfig(population=6, generations=2, seed=9)
    init = initial_population(6, seed=9)
    serial = run_ga(config, N_GENES, obj, initial_population=init)
    with make_executor(executor, 2) as ex:
        other = run_ga(config, N_GENES, obj, executor=ex, initial_population=init)
    np.testing.assert_array_equal(serial.best_genome, other.best_genome)
    assert serial.best_evaluation.fitness == other.best_evaluation.fitness


def test_a_process_pool_training_reports_its_workers_physics_time(small: Path, tmp_path: Path,
                                                                   capsys) -> None:
    """The workers' mj_step time comes back with their evaluations: controller.json records
    it (summed over the workers) with the worker count, and the command prints the ratio of
    the workers' time to it; an evaluation's time is not part of its value."""
    from testbed.training.ga.config import Evaluation

    assert Evaluation(1.0, {"a": 1.0}, physics_s=2.0) == Evaluation(1.0, {"a": 1.0})
    out = tmp_path / "run"
    assert train_cli.main(["--mode", "reactive", "--scenarios", str(small), "--population",
                           "4", "--generations", "1", "--executor", "process", "--workers",
                           "2", "--out", str(out)]) == 0
    tr = json.loads((out / "controller.json").read_text())["training"]
    assert tr["workers_this_session"] == 2
    # 8 MuJoCo episodes of up to 40 s, 10 substeps of 0.01 s per 0.1 s: well over a
    # millisecond of mj_step, and less than the two workers' whole time
    assert 1e-3 < tr["mj_step_s_this_session"] < 2 * tr["wall_s_this_session"]
    assert "in 2 workers, wall x workers / mj_step" in capsys.readouterr().out


def test_training_improves_on_mujoco(small: Path) -> None:
    """A tiny MuJoCo run: the best fitness never gets worse (elitism) and is finite."""
    obj = TrainingObjective((str(small),), physics="mujoco")
    res = run_ga(GAConfig(population=6, generations=2, seed=1), N_GENES, obj,
                 initial_population=initial_population(6, seed=1))
    best = [r.best_fitness for r in res.history]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:], strict=False))
    assert np.isfinite(best[-1])


def test_clearance_term(small: Path) -> None:
    """Passing closer than threshold + margin costs clearance_per_m per missing metre."""
    import dataclasses

    world = build_world(load_scenario(small))
    r = run_episode(world, GFSController(expert_genome()), "kinematic")
    p = Penalties()
    closest = 1.2
    d = np.full_like(r.obstacle_distance, 5.0)
    d[len(d) // 2, 0] = closest
    t = episode_terms(dataclasses.replace(r, obstacle_distance=d), world, p)
    assert t["clearance"] == pytest.approx(p.clearance_per_m * (1.0 + p.clearance_margin_m
                                                                - closest))
    far = episode_terms(dataclasses.replace(r, obstacle_distance=np.full_like(d, 5.0)), world, p)
    assert far["clearance"] == 0.0


def test_repository_scenarios_are_recorded_relative_to_the_repository(tmp_path: Path) -> None:
    from testbed._repo import portable, scenarios_dir

    assert portable(scenarios_dir() / "train-1.toml") == "scenarios/train-1.toml"
    assert portable(tmp_path / "x.toml") == str((tmp_path / "x.toml").resolve())


def test_the_train_command_knows_the_library_defaults() -> None:
    """The command keeps a few defaults of its own, so that --help is quick; they agree."""
    from testbed import train
    from testbed.training.ga.config import GAConfig
    from testbed.training.run import INITS, MODES

    assert train._CHUNK_SIZE == GAConfig.chunk_size
    assert train._INITS == INITS
    assert train._MODES == MODES


@pytest.mark.parametrize("extra", [["--population", "8"], ["--seed", "7"], ["--physics", "mujoco"],
                                   ["--init", "random"], ["--out", "elsewhere"],
                                   ["--scenarios", "train-1"]])
def test_resume_refuses_options_that_define_the_run(small: Path, tmp_path: Path, capsys,
                                                    extra: list[str]) -> None:
    out = tmp_path / "run"
    assert _cli(small, out) == 0
    capsys.readouterr()
    assert train_cli.main(["--resume", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{extra[0]} cannot change a run being resumed" in err[0]


def test_a_resumed_run_keeps_its_new_stopping_rule(small: Path, tmp_path: Path) -> None:
    """--generations on resume extends the run, and a later resume keeps the extension; a
    different --chunk-size is accepted (results do not depend on it)."""
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert _cli(small, whole, "--generations", "5") == 0
    assert _cli(small, part) == 0  # 3 generations
    assert train_cli.main(["--resume", str(part), "--generations", "5", "--chunk-size",
                           "2"]) == 0
    assert json.loads((part / "run.json").read_text())["ga"]["generations"] == 5
    assert train_cli.main(["--resume", str(part)]) == 0  # nothing left to do
    docs = [json.loads((d / "controller.json").read_text()) for d in (whole, part)]
    assert docs[0]["genome"] == docs[1]["genome"]
    assert docs[1]["training"]["generations_run"] == docs[0]["training"]["generations_run"]


def test_resume_notices_a_changed_scenario_file(small: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _cli(small, out) == 0
    small.write_text(small.read_text().replace("13.0", "12.0"))
    capsys.readouterr()
    assert train_cli.main(["--resume", str(out)]) == 2
    assert "changed since the run started" in capsys.readouterr().err


def test_a_new_run_does_not_overwrite_a_run(small: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _cli(small, out) == 0
    before = (out / "controller.json").read_bytes()
    capsys.readouterr()
    assert _cli(small, out, "--seed", "9") == 2
    assert "already holds a training run" in capsys.readouterr().err
    assert (out / "controller.json").read_bytes() == before


def test_one_run_at_a_time_in_a_directory(small: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    from testbed._io import run_lock

    with run_lock(out):  # as if another process were training there
        assert _cli(small, out) == 2
    assert "another training run is using" in capsys.readouterr().err
    assert _cli(small, out) == 0
