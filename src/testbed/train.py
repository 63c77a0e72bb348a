"""CLI: ``python -m testbed.train``: tune the fuzzy controllers with a GA, episodes in the loop."""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, fields
from importlib import metadata
from pathlib import Path
from typing import Any

from testbed.checkpoint import atomic_write_json, atomic_write_text
from testbed.cli import ArgParser, int_at_least, path_arg, prepare_out_dir, run_cli
from testbed.errors import TestbedError
from testbed.evaluate import scenario_argument, scenarios_dir
from testbed.executors import EXECUTOR_NAMES, make_executor
from testbed.fitness import Penalties, TrainingObjective, scenario_paths
from testbed.ga import GAConfig, GAResult, GenerationRecord, run_ga
from testbed.genome import N_GENES, initial_population
from testbed.gfs import controller_dict
from testbed.physics import BACKENDS
from testbed.physics.mujoco import STEP_TIMER
from testbed.regression import file_sha256
from testbed.scenario import load_scenario

DEFAULT_TRAINING = ("train-1", "train-2")
DEFAULT_OUT = Path("runs/default")
_PACKAGES = ("testbed", "mujoco", "numpy", "scipy", "scikit-fuzzy", "deap")
_RUN_FILE = "run.json"


class RunError(TestbedError):
    """A run directory cannot be used (missing for --resume, or settings differ)."""


class SettingError(TestbedError):
    """A training option has a bad value."""


def parse_penalties(items: Sequence[str]) -> Penalties:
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


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide a result."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _scenario_list(names: list[str] | None) -> list[Path]:
    """Scenario arguments: file paths, or names of files in scenarios/."""
    paths = []
    for item in names or list(DEFAULT_TRAINING):
        p = scenario_argument(item)
        load_scenario(p)  # validate early, with a clear message
        paths.append(p)
    return paths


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


def plot_curve(result: GAResult, path: Path) -> Path:
    """The training curve: best and mean fitness per generation."""
    from testbed.plots import plt

    gens = [r.generation for r in result.history]
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    ax.plot(gens, [r.best_fitness for r in result.history], label="best", color="tab:blue")
    ax.plot(gens, [r.mean_fitness for r in result.history], label="mean", color="tab:orange",
            alpha=0.7)
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (total path length + penalties) [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(f"training: best {result.best_evaluation.fitness:.2f} m "
                 f"(stopped: {result.stopped_because})")
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=120, format="png")
    os.replace(tmp, path)  # atomic, like every other file of a run
    plt.close(fig)
    return path


def _portable(path: Path) -> str:
    """A scenario file as recorded in controller.json: relative to the repository's root
    (e.g. ``scenarios/train-1.toml``) when it lies inside it, else absolute (the file's
    SHA-256 is recorded beside it)."""
    full = path.resolve()
    root = scenarios_dir().parent
    return full.relative_to(root).as_posix() if full.is_relative_to(root) else str(full)


def _run_settings(args: argparse.Namespace, scenarios: list[Path]) -> dict[str, Any]:
    return {"scenarios": [str(p.resolve()) for p in scenarios], "physics": args.physics}


_INITS = ("expert", "random")  # the first generation: seeded with the expert genome, or uniform

# options that define a run: given with --resume they are an error, not silently ignored
_RUN_DEFINING = ("scenarios", "physics", "population", "seed", "init", "penalty", "out")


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


def train(args: argparse.Namespace) -> Path:
    """Run (or resume) a training run and write its outputs; returns controller.json."""
    resume = args.resume is not None
    if resume:
        given = [name for name in _RUN_DEFINING if getattr(args, name) not in (None, [])]
        if given:
            raise RunError(f"{args.resume}: --{given[0]} cannot change a run being resumed "
                           f"(its settings are in {_RUN_FILE})")
    run_dir: Path = args.resume or args.out or DEFAULT_OUT
    if resume and not (run_dir / _RUN_FILE).exists():
        raise RunError(f"{run_dir}: no training run to resume (no {_RUN_FILE})")
    prepare_out_dir(run_dir)
    with _run_lock(run_dir):
        return _train_locked(args, run_dir, resume)


def _resumed_settings(args: argparse.Namespace, settings_path: Path
                      ) -> tuple[list[Path], Penalties, GAConfig]:
    """The saved run's scenarios, penalties and GA settings (with the stopping rules and the
    chunk size that ``args`` may change), after checking its scenario files are unchanged."""
    try:
        saved = json.loads(settings_path.read_text())
        settings = saved["settings"]
        scenarios = [Path(p) for p in settings["scenarios"]]
        args.physics = settings["physics"]
        args.init = settings.get("init", "expert")
        penalties = Penalties(**settings.get("penalties", {}))
        hashes = settings.get("scenario_sha256")
        config = GAConfig(**{**saved["ga"], **{k: v for k, v in (
            ("generations", args.generations), ("stall_generations", args.stall),
            ("chunk_size", args.chunk_size)) if v is not None}})
        if not scenarios:
            raise ValueError("no scenarios")
        if args.physics not in BACKENDS or args.init not in _INITS:
            raise ValueError(f"physics {args.physics!r} or init {args.init!r} is not known")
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
        if hashes is not None and file_sha256(path) != hashes[i]:
            raise RunError(f"{path}: scenario file changed since the run started (its SHA-256 "
                           f"is in {settings_path.name}); start a new run")
    if config.__dict__ != saved["ga"]:  # a later resume continues with the new stopping rules
        atomic_write_json(settings_path, {**saved, "ga": config.__dict__})
    return scenarios, penalties, config


def _train_locked(args: argparse.Namespace, run_dir: Path, resume: bool) -> Path:
    settings_path = run_dir / _RUN_FILE
    if resume:
        scenarios, penalties, config = _resumed_settings(args, settings_path)
    else:
        if settings_path.exists():
            raise RunError(f"{run_dir}: already holds a training run: continue it with "
                           f"--resume {run_dir}, or choose another --out")
        args.physics = args.physics or "mujoco"
        args.init = args.init or "expert"
        scenarios = _scenario_list(args.scenarios)
        penalties = parse_penalties(args.penalty)
        if penalties.energy_per_kj > 0 and args.physics == "kinematic":
            raise SettingError("--penalty energy_per_kj needs --physics mujoco (the kinematic "
                               "model has no actuator work)")
        try:
            config = GAConfig(
                population=64 if args.population is None else args.population,
                generations=100 if args.generations is None else args.generations,
                stall_generations=20 if args.stall is None else args.stall,
                seed=0 if args.seed is None else args.seed,
                chunk_size=GAConfig.chunk_size if args.chunk_size is None else args.chunk_size)
        except ValueError as exc:
            raise SettingError(str(exc)) from None
    objective = TrainingObjective(scenario_paths(scenarios), physics=args.physics,
                                  penalties=penalties)
    objective.worlds()  # every scenario builds, before the run is recorded or any episode
    if not resume:
        atomic_write_json(settings_path, {"settings": {
            **_run_settings(args, scenarios), "init": args.init,
            "scenario_sha256": [file_sha256(p) for p in scenarios],
            "penalties": asdict(penalties)}, "ga": config.__dict__})
    t0 = time.perf_counter()
    step_s0 = STEP_TIMER["seconds"]
    progress = Progress(config.generations)
    with make_executor(args.executor, args.workers) as executor:
        try:
            # on resume the checkpoint's population wins; without a checkpoint yet, the run
            # starts again from the first generation it was set up with
            init = initial_population(config.population, config.seed,
                                      seeded=args.init == "expert")
            result = run_ga(config, N_GENES, objective, executor=executor, run_dir=run_dir,
                            resume=resume, initial_population=init, on_generation=progress)
        finally:
            progress.close()
    wall = time.perf_counter() - t0
    # mj_step time is only seen where the episodes run in this process
    in_process = args.executor == "serial" and args.physics == "mujoco"
    physics_s = STEP_TIMER["seconds"] - step_s0 if in_process else None
    extra = {
        "training": {
            "scenarios": [load_scenario(p).name for p in scenarios],
            "scenario_files": [_portable(p) for p in scenarios],
            "scenario_sha256": [file_sha256(p) for p in scenarios],
            "physics": args.physics,
            "seed": config.seed,
            "init": args.init,
            "ga": config.__dict__,
            "penalties": asdict(penalties),
            "generations_run": result.generations_run,
            "stopped_because": result.stopped_because,
            "wall_s_this_session": wall,
            "mj_step_s_this_session": physics_s,
        },
        "fitness": result.best_evaluation.fitness,
        "fitness_terms": dict(result.best_evaluation.terms),
        "versions": package_versions(),
    }
    doc = controller_dict(result.best_genome, objective.universes, extra)
    out = run_dir / "controller.json"
    atomic_write_json(out, doc)
    _export_matlab(result.best_genome, objective.universes, run_dir)
    plot_curve(result, run_dir / "training_curve.png")
    return out


def _export_matlab(genome, universes, run_dir: Path) -> None:  # noqa: ANN001
    from testbed.fis_export import to_matlab_fis
    from testbed.genome import fis_pair

    for fis, name in zip(fis_pair(genome, universes), ("fis1_target", "fis2_obstacle"),
                         strict=True):
        atomic_write_text(run_dir / f"{name}.fis", to_matlab_fis(fis, name))


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.train", description=__doc__)
    p.add_argument("--scenarios", nargs="+", help="scenario files or names in scenarios/ "
                   f"(default: {' '.join(DEFAULT_TRAINING)})")
    p.add_argument("--physics", choices=BACKENDS, default=None, help="default mujoco")
    p.add_argument("--executor", choices=EXECUTOR_NAMES, default="serial")
    p.add_argument("--workers", type=int_at_least(1), default=None,
                   help="worker processes (process, ray)")
    p.add_argument("--population", type=int_at_least(2), default=None, help="default 64")
    p.add_argument("--generations", type=int_at_least(0), default=None, help="default 100")
    p.add_argument("--stall", type=int_at_least(1), default=None,
                   help="stop after this many generations without improvement (default 20)")
    p.add_argument("--seed", type=int_at_least(0), default=None, help="default 0")
    p.add_argument("--chunk-size", type=int_at_least(1), default=None,
                   help="most genomes per lockstep batch (memory bound; a generation is split "
                        "into at least one batch per worker; results do not depend on it; "
                        f"default {GAConfig.chunk_size})")
    p.add_argument("--init", choices=_INITS, default=None,
                   help="first generation: the expert genome, perturbations of it and random "
                        "genomes (default), or all random")
    p.add_argument("--penalty", action="append", default=[], metavar="NAME=VALUE",
                   help="change a fitness penalty weight (repeatable; e.g. "
                        "clearance_margin_m=0.25; see testbed.fitness.Penalties)")
    p.add_argument("--resume", type=path_arg, default=None, metavar="RUN_DIR",
                   help="continue the run in RUN_DIR (with its own settings; --generations, "
                        "--stall and --chunk-size may change)")
    p.add_argument("--out", type=path_arg, default=None, metavar="RUN_DIR",
                   help=f"a new run's directory (default {DEFAULT_OUT}; it must not hold a "
                        "run already)")
    args = p.parse_args(argv)

    def body() -> int:
        # a polite kill (SIGTERM, as from a cluster's scheduler) stops like Ctrl-C: the workers
        # are shut down and the last checkpoint stays valid
        previous = signal.signal(signal.SIGTERM, _interrupt)
        try:
            path = train(args)
        finally:
            signal.signal(signal.SIGTERM, previous)
        doc = json.loads(path.read_text())
        print(f"best fitness {doc['fitness']:.2f} m; terms "
              + ", ".join(f"{k} {v:.2f}" for k, v in doc["fitness_terms"].items() if v))
        tr = doc["training"]
        wall, step = tr["wall_s_this_session"], tr["mj_step_s_this_session"]
        note = f", mj_step {step:.0f} s, wall / mj_step {wall / step:.2f}" if step else ""
        print(f"training wall {wall:.0f} s{note}")
        print(f"wrote {path}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
