"""A run checkpointed by the flat-package code still resumes, and continues exactly."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from testbed import train as train_cli

from _support import REPO

OLD_RUN = REPO / "tests" / "data" / "checkpoint_v1"


def _old_run(tmp_path: Path, name: str) -> Path:
    """A copy of the old run, pointed at its scenario's new place."""
    run = tmp_path / name
    run.mkdir()
    shutil.copy(OLD_RUN / "checkpoint.pkl", run / "checkpoint.pkl")
    scenario = shutil.copy(OLD_RUN / "flat.toml", tmp_path / "flat.toml")
    settings = json.loads((OLD_RUN / "run.json").read_text())
    settings["settings"]["scenarios"] = [str(Path(scenario).resolve())]  # its path moved
    (run / "run.json").write_text(json.dumps(settings))
    return run


_KEYS = ("generation", "best_fitness", "mean_fitness", "total_evaluations", "mutation_step",
         "stall")


def _log(run: Path) -> list[dict]:
    return [{k: r[k] for k in _KEYS} for r in map(json.loads, (run / "log.jsonl").read_text()
                                                   .splitlines())]


def test_a_checkpoint_written_before_the_move_resumes_exactly(tmp_path: Path) -> None:
    """Its pickle names ``testbed.ga.GAConfig`` and friends, which now live in
    ``testbed.training.ga.config``. Resumed from generation 2 to 4, the run keeps the old
    code's records of generations 0-2 exactly (tests/data/checkpoint_v1), and continues
    exactly: resuming to 3 and then to 4 gives the same records and genome. (Generations
    3-4 differ from the old code's own: the sensing changed since.)"""
    run = _old_run(tmp_path, "run")
    assert b"testbed.ga" in (run / "checkpoint.pkl").read_bytes()  # the old class paths
    assert train_cli.main(["--resume", str(run), "--generations", "4"]) == 0
    expected = json.loads((OLD_RUN / "expected_log.json").read_text())
    log = _log(run)
    assert [r["generation"] for r in log] == [0, 1, 2, 3, 4]
    assert log[:3] == expected[:3]
    steps = _old_run(tmp_path, "steps")
    assert train_cli.main(["--resume", str(steps), "--generations", "3"]) == 0
    assert train_cli.main(["--resume", str(steps), "--generations", "4"]) == 0
    assert _log(steps) == log
    a = json.loads((run / "controller.json").read_text())
    b = json.loads((steps / "controller.json").read_text())
    assert a["genome"] == b["genome"] and a["fitness"] == b["fitness"]
    assert a["fitness"] == pytest.approx(log[-1]["best_fitness"], rel=0, abs=0)


def test_old_names_are_mapped_but_nothing_else_is_allowed() -> None:
    from testbed.training.ga import checkpoint

    assert set(checkpoint._RENAMED) == {("testbed.ga", n) for n in checkpoint._RECORDS}
    for module, name in checkpoint._RENAMED.values():
        assert (module, name) in checkpoint._CHECKPOINT_GLOBALS
