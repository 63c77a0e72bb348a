"""A run checkpointed by the flat-package code still resumes, and continues exactly."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from testbed import train as train_cli

from _support import REPO

OLD_RUN = REPO / "tests" / "data" / "checkpoint_v1"


def test_a_checkpoint_written_before_the_move_resumes_exactly(tmp_path: Path) -> None:
    """Its pickle names ``testbed.ga.GAConfig`` and friends, which now live in
    ``testbed.training.ga.config``: resumed from generation 2 to 4, the run's records equal
    those of the old code's uninterrupted 4-generation run (tests/data/checkpoint_v1)."""
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(OLD_RUN / "checkpoint.pkl", run / "checkpoint.pkl")
    scenario = shutil.copy(OLD_RUN / "flat.toml", tmp_path / "flat.toml")
    settings = json.loads((OLD_RUN / "run.json").read_text())
    settings["settings"]["scenarios"] = [str(Path(scenario).resolve())]  # its path moved
    (run / "run.json").write_text(json.dumps(settings))
    assert b"testbed.ga" in (run / "checkpoint.pkl").read_bytes()  # the old class paths
    assert train_cli.main(["--resume", str(run), "--generations", "4"]) == 0
    log = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    expected = json.loads((OLD_RUN / "expected_log.json").read_text())
    keys = ("generation", "best_fitness", "mean_fitness", "total_evaluations", "mutation_step",
            "stall")
    assert [{k: r[k] for k in keys} for r in log] == expected
    doc = json.loads((run / "controller.json").read_text())
    assert doc["fitness"] == pytest.approx(expected[-1]["best_fitness"], rel=0, abs=0)


def test_old_names_are_mapped_but_nothing_else_is_allowed() -> None:
    from testbed.training.ga import checkpoint

    assert set(checkpoint._RENAMED) == {("testbed.ga", n) for n in checkpoint._RECORDS}
    for module, name in checkpoint._RENAMED.values():
        assert (module, name) in checkpoint._CHECKPOINT_GLOBALS
