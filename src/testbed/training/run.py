"""A training run: its settings, its directory (run.json, a lock, resume) and its outputs."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from testbed import _repo
from testbed._io import atomic_write_json, atomic_write_text, prepare_out_dir
from testbed.errors import RunError, SettingError
from testbed.scenario.load import load_scenario
from testbed.sim.physics import BACKENDS
from testbed.training.executors import make_executor
from testbed.training.fitness import Penalties, TrainingObjective, scenario_paths
from testbed.training.ga.config import GAConfig, GAResult, GenerationRecord
from testbed.training.ga.loop import run_ga

DEFAULT_OUT = Path("runs/default")
RUN_FILE = "run.json"
INITS = ("expert", "random")  # the first generation: seeded with the expert genome, or uniform
# settings that define a run: given with a resume they are an error, not silently ignored
_RUN_DEFINING = ("scenarios", "physics", "population", "seed", "init", "penalties", "out")


@dataclass(frozen=True)
class TrainSettings:
    """What `train` is asked to do (None: the default, or, on a resume, the run's own).

    Attributes:
        scenarios: Scenario files (default: the paper's training scenarios).
        physics: "mujoco" (default) or "kinematic".
        executor: "serial", "process" or "ray".
        workers: Worker processes of the process and Ray executors (None: one per CPU).
        population: Individuals per generation (default 64).
        generations: Most bred generations (default 100).
        stall: Stop after this many generations without improvement (default 20).
        seed: The GA's seed (default 0).
        chunk_size: Most genomes per lockstep batch (results do not depend on it).
        init: "expert" (default: the expert genome and perturbations of it) or "random".
        penalties: ``NAME=VALUE`` changes of the fitness's penalty weights.
        resume: Continue the run in this directory (only generations, stall and chunk_size
            may change).
        out: A new run's directory (default runs/default).
        progress: Show a progress bar on stderr.
    """

    scenarios: tuple[Path, ...] | None = None
    physics: str | None = None
    executor: str = "serial"
    workers: int | None = None
    population: int | None = None
    generations: int | None = None
    stall: int | None = None
    seed: int | None = None
    chunk_size: int | None = None
    init: str | None = None
    penalties: tuple[str, ...] = ()
    resume: Path | None = None
    out: Path | None = None
    progress: bool = True


@dataclass(frozen=True)
class _Run:
    """A run's resolved settings: what the GA and the fitness are given."""

    scenarios: list[Path]
    physics: str
    init: str
    penalties: Penalties
    config: GAConfig


def parse_penalties(items: tuple[str, ...] | list[str]) -> Penalties:
    """The default penalties with ``NAME=VALUE`` overrides (NAME: a field of `Penalties`).

    Raises:
        SettingError: For an unknown name, or a value that is not a finite number >= 0.
    """
    valid = [f.name for f in fields(Penalties)]
    values: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in valid:
            raise SettingError(f"--penalty {item!r}: expected NAME=VALUE, NAME one of "
                               f"{', '.join(valid)}")
        try:
            value = float(text)
        except ValueError:
            raise SettingError(f"--penalty {item!r}: {text.strip()!r} is not a number") from None
        if not math.isfinite(value) or value < 0:
            raise SettingError(f"--penalty {item!r}: the value must be a finite number >= 0")
        values[name] = value
    return Penalties(**values)


class Progress:
    """A tqdm progress bar over generations: best and mean fitness, evaluations/s, ETA."""

    def __init__(self, total: int, start: int = 0) -> None:
        from tqdm import tqdm

        # shown after a second, so that an input error raised at once prints only itself
        self.bar = tqdm(total=total + 1, initial=start, unit="gen", dynamic_ncols=True,
                        file=sys.stderr, desc="training", delay=1.0)

    def __call__(self, rec: GenerationRecord) -> None:
        """Update after a generation."""
        if self.bar.n == 0 and rec.generation > 0:  # a resumed run: count the earlier ones
            self.bar.n = self.bar.last_print_n = self.bar.initial = rec.generation
        self.bar.set_postfix_str(f"gen {rec.generation} best {rec.best_fitness:.2f} "
                                 f"mean {rec.mean_fitness:.1f} {rec.evals_per_s:.1f} eval/s")
        self.bar.update(1)

    def close(self) -> None:
        """Finish the bar."""
        self.bar.close()


@contextmanager
def _run_lock(run_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on a run directory (one training run at a time in it)."""
    import fcntl

    fd = os.open(run_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RunError(f"{run_dir}: another training run is using this directory"
                           ) from None
        yield
    finally:
        os.close(fd)  # releases the lock


def train(settings: TrainSettings) -> Path:
    """Run (or resume) a training run and write its outputs; returns controller.json.

    Raises:
        RunError: For a run directory that cannot be used (none to resume, one already
            there, another run holding it, a setting that cannot change on resume).
        SettingError: For a bad training setting.
    """
    resume = settings.resume is not None
    if resume:
        given = [name for name in _RUN_DEFINING if getattr(settings, name) not in (None, ())]
        if given:
            flag = "penalty" if given[0] == "penalties" else given[0]
            raise RunError(f"{settings.resume}: --{flag} cannot change a run being resumed "
                           f"(its settings are in {RUN_FILE})")
    run_dir: Path = settings.resume or settings.out or DEFAULT_OUT
    if resume and not (run_dir / RUN_FILE).exists():
        raise RunError(f"{run_dir}: no training run to resume (no {RUN_FILE})")
    prepare_out_dir(run_dir)
    with _run_lock(run_dir):
        run = _resumed(settings, run_dir / RUN_FILE) if resume else _new(settings, run_dir)
        return _train_locked(settings, run, run_dir, resume)


def _new(settings: TrainSettings, run_dir: Path) -> _Run:
    """A new run's settings, with the defaults filled in and every scenario checked."""
    if (run_dir / RUN_FILE).exists():
        raise RunError(f"{run_dir}: already holds a training run: continue it with "
                       f"--resume {run_dir}, or choose another --out")
    physics = settings.physics or "mujoco"
    scenarios = list(settings.scenarios or _repo.default_training())
    for p in scenarios:
        load_scenario(p)  # validate early, with a clear message
    penalties = parse_penalties(settings.penalties)
    if penalties.energy_per_kj > 0 and physics == "kinematic":
        raise SettingError("--penalty energy_per_kj needs --physics mujoco (the kinematic "
                           "model has no actuator work)")
    try:
        config = GAConfig(
            population=64 if settings.population is None else settings.population,
            generations=100 if settings.generations is None else settings.generations,
            stall_generations=20 if settings.stall is None else settings.stall,
            seed=0 if settings.seed is None else settings.seed,
            chunk_size=(GAConfig.chunk_size if settings.chunk_size is None
                        else settings.chunk_size))
    except ValueError as exc:
        raise SettingError(str(exc)) from None
    return _Run(scenarios, physics, settings.init or "expert", penalties, config)


def _resumed(settings: TrainSettings, settings_path: Path) -> _Run:
    """The saved run's settings (with the stopping rules and the chunk size that a resume may
    change), after checking its scenario files are unchanged."""
    try:
        saved = json.loads(settings_path.read_text())
        stored = saved["settings"]
        scenarios = [Path(p) for p in stored["scenarios"]]
        physics, init = stored["physics"], stored.get("init", "expert")
        penalties = Penalties(**stored.get("penalties", {}))
        hashes = stored.get("scenario_sha256")
        config = GAConfig(**{**saved["ga"], **{k: v for k, v in (
            ("generations", settings.generations), ("stall_generations", settings.stall),
            ("chunk_size", settings.chunk_size)) if v is not None}})
        if not scenarios:
            raise ValueError("no scenarios")
        if physics not in BACKENDS or init not in INITS:
            raise ValueError(f"physics {physics!r} or init {init!r} is not known")
        if hashes is not None and (not isinstance(hashes, list) or len(hashes) != len(scenarios)
                                   or not all(isinstance(h, str) for h in hashes)):
            raise ValueError("scenario_sha256 must list one hash per scenario")
    except (OSError, ValueError, KeyError, TypeError, OverflowError, RecursionError,
            AttributeError) as exc:
        raise RunError(f"{settings_path}: corrupt run settings ({type(exc).__name__}: "
                       f"{exc})") from None
    for i, path in enumerate(scenarios):
        if not path.is_file():
            raise RunError(f"{path}: scenario file of the run not found")
        if hashes is not None and _repo.file_sha256(path) != hashes[i]:
            raise RunError(f"{path}: scenario file changed since the run started (its SHA-256 "
                           f"is in {settings_path.name}); start a new run")
    if config.__dict__ != saved["ga"]:  # a later resume continues with the new stopping rules
        atomic_write_json(settings_path, {**saved, "ga": config.__dict__})
    return _Run(scenarios, physics, init, penalties, config)


def _train_locked(settings: TrainSettings, run: _Run, run_dir: Path, resume: bool) -> Path:
    from testbed.control.genome import N_GENES, initial_population
    from testbed.sim.physics.mujoco import STEP_TIMER

    objective = TrainingObjective(scenario_paths(run.scenarios), physics=run.physics,
                                  penalties=run.penalties)
    objective.worlds()  # every scenario builds, before the run is recorded or any episode
    if not resume:
        atomic_write_json(run_dir / RUN_FILE, {"settings": {
            "scenarios": [str(p.resolve()) for p in run.scenarios], "physics": run.physics,
            "init": run.init, "scenario_sha256": [_repo.file_sha256(p) for p in run.scenarios],
            "penalties": asdict(run.penalties)}, "ga": run.config.__dict__})
    t0 = time.perf_counter()
    step_s0 = STEP_TIMER["seconds"]
    progress = Progress(run.config.generations) if settings.progress else None
    with make_executor(settings.executor, settings.workers) as executor:
        try:
            # on resume the checkpoint's population wins; without a checkpoint yet, the run
            # starts again from the first generation it was set up with
            init = initial_population(run.config.population, run.config.seed,
                                      seeded=run.init == "expert")
            result = run_ga(run.config, N_GENES, objective, executor=executor, run_dir=run_dir,
                            resume=resume, initial_population=init, on_generation=progress)
        finally:
            if progress is not None:
                progress.close()
    wall = time.perf_counter() - t0
    # mj_step time is only seen where the episodes run in this process
    in_process = settings.executor == "serial" and run.physics == "mujoco"
    physics_s = STEP_TIMER["seconds"] - step_s0 if in_process else None
    return _write_outputs(run, result, objective, run_dir, wall, physics_s)


def _write_outputs(run: _Run, result: GAResult, objective: TrainingObjective, run_dir: Path,
                   wall: float, physics_s: float | None) -> Path:
    """controller.json, the MATLAB .fis exports and the training curve."""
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
            "init": run.init,
            "ga": run.config.__dict__,
            "penalties": asdict(run.penalties),
            "generations_run": result.generations_run,
            "stopped_because": result.stopped_because,
            "wall_s_this_session": wall,
            "mj_step_s_this_session": physics_s,
        },
        "fitness": result.best_evaluation.fitness,
        "fitness_terms": dict(result.best_evaluation.terms),
        "versions": _repo.package_versions(),
    }
    out = run_dir / "controller.json"
    atomic_write_json(out, controller_dict(result.best_genome, objective.universes, extra))
    for fis, name in zip(fis_pair(result.best_genome, objective.universes),
                         ("fis1_target", "fis2_obstacle"), strict=True):
        atomic_write_text(run_dir / f"{name}.fis", to_matlab_fis(fis, name))
    training_curve(result, run_dir / "training_curve.png")
    return out


__all__ = ["DEFAULT_OUT", "INITS", "RUN_FILE", "TrainSettings", "parse_penalties", "train"]
