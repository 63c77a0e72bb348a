"""A training run's outputs: controller.json, the MATLAB .fis exports and the training curves."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from testbed import _repo
from testbed._io import atomic_write_json, atomic_write_text
from testbed.scenario.load import load_scenario

if TYPE_CHECKING:
    from testbed.training.fitness import TrainingObjective
    from testbed.training.ga.config import GAResult
    from testbed.training.run import _Run


def stage_outputs(run: _Run, result: GAResult, objective: TrainingObjective, where: Path
                  ) -> None:
    """A curriculum stage's best controller and curve, in its own directory."""
    from testbed.control.files import controller_dict
    from testbed.results.figures import training_curve

    atomic_write_json(where / "controller.json", controller_dict(
        result.best_genome, objective.universes, {"fitness": result.best_evaluation.fitness,
                                                  "fitness_terms": dict(
                                                      result.best_evaluation.terms)},
        run.steers(), run.replanning))
    training_curve(result, where / "training_curve.png")


def write_outputs(run: _Run, result: GAResult, objective: TrainingObjective, run_dir: Path,
                  wall: float, physics_s: float | None, workers: int) -> Path:
    """controller.json (steering with the run's file guidance, `_Run.steers`), the MATLAB
    .fis exports and the training curve."""
    from testbed.control.files import controller_dict
    from testbed.control.fis.matlab import to_matlab_fis
    from testbed.control.genome import fis_pair
    from testbed.results.figures import training_curve

    extra: dict[str, Any] = {
        "training": {
            "scenarios": [load_scenario(p).name for p in run.scenarios],
            "scenario_files": [_repo.portable(p) for p in run.scenarios],
            "scenario_sha256": [_repo.file_sha256(p) for p in run.scenarios],
            "physics": run.physics,
            "seed": run.config.seed,
            **run.init_record(),
            **run.record(),
            "ga": run.config.__dict__,
            "penalties": asdict(run.penalties),
            "generations_run": result.generations_run,
            "stopped_because": result.stopped_because,
            "wall_s_this_session": wall,
            "mj_step_s_this_session": physics_s,  # summed over the workers
            "workers_this_session": workers,
        },
        "fitness": result.best_evaluation.fitness,
        "fitness_terms": dict(result.best_evaluation.terms),
        "versions": _repo.package_versions(),
    }
    out = run_dir / "controller.json"
    atomic_write_json(out, controller_dict(result.best_genome, objective.universes, extra,
                                           run.steers(), run.replanning))
    for fis, name in zip(fis_pair(result.best_genome, objective.universes),
                         ("fis1_target", "fis2_obstacle"), strict=True):
        atomic_write_text(run_dir / f"{name}.fis", to_matlab_fis(fis, name))
    training_curve(result, run_dir / "training_curve.png")
    return out
