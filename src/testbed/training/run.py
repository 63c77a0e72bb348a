"""A training run: its settings, its directory (run.json, a lock, resume) and its outputs.

Two modes. ``guided`` (the default): a planner-guided GFS trained on generated maps
(``maps``, seeds from `TRAINING_SEED`, written into the run as scenario files; given
scenarios count too), with a per-map fitness (each map's terms in plan lengths, its penalties
capped) and a curriculum from open to cluttered: the more open half of the maps first, then
all of them, each stage a GA run of its own (``stage-1/``, ``stage-2/``) that starts from the
last population of the one before. ``reactive``: the paper's GFS on the paper's training
scenarios with the paper's fitness (plain sums), as one GA run.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from testbed import _repo
from testbed._io import atomic_write_json, prepare_out_dir, run_lock
from testbed.control.files import replanning_of, replanning_record
from testbed.control.replanning import Replanning
from testbed.errors import RunError, SettingError
from testbed.planning.guide import Guidance
from testbed.scenario.load import load_scenario
from testbed.sim.physics import BACKENDS
from testbed.training.curriculum import curriculum
from testbed.training.executors import make_executor
from testbed.training.first_generation import INITS, WARM_START, first_genome, recorded_start
from testbed.training.fitness import (
    Penalties,
    TrainingObjective,
    parse_penalties,
    scenario_paths,
    write_guides,
)
from testbed.training.ga.config import GAConfig
from testbed.training.ga.loop import PHYSICS_SEEN, run_ga
from testbed.training.outputs import stage_outputs, write_outputs
from testbed.training.steering import parse_guidance, parse_replanning, run_guidance
from testbed.training.worlds import admitted_seeds, orbital_maps

DEFAULT_OUT = Path("runs/default")
RUN_FILE = "run.json"
MODES = ("guided", "reactive")
# settings that define a run: given with a resume they are an error, not silently ignored
_RUN_DEFINING = ("scenarios", "physics", "population", "seed", "init", "init_from",
                 "penalties", "out", "mode", "maps", "guidance", "run_guidance", "world",
                 "replanning", "rock_abundance", "sensing_range_m")
GUIDES_FILE = "guides.npz"  # the plans of a guided or per-map run's scenarios
MAPS_DIR = "maps"  # a guided run's generated training maps, as scenario files
# a guided run's defaults (the reactive run keeps the paper's: population 64, 100, 20)
GUIDED_MAPS = 20
GUIDED_POPULATION = 32
GUIDED_GENERATIONS = 20
GUIDED_STALL = 8
MAP_CAP = 3.0  # the most penalty one map adds to a per-map fitness [plan lengths]


@dataclass(frozen=True)
class TrainSettings:
    """What `train` is asked to do (None: the default, or, on a resume, the run's own).

    Attributes:
        mode: "guided" (default) or "reactive" (see the module docstring).
        maps: Generated training maps (guided default 20 without ``scenarios``, else 0).
        map_size_m: Side of the generated maps in [m] (their relief and distances scale).
        scenarios: Scenario files (reactive default: the paper's training scenarios).
        physics: "mujoco" (default) or "kinematic".
        executor: "serial", "process" or "ray".
        workers: Worker processes of the process and Ray executors (None: one per CPU).
        population: Individuals per generation (default 32 guided, 64 reactive).
        generations: Most bred generations, over all stages (default 20 guided, 100
            reactive).
        stall: Stop a stage after this many generations without improvement (default 8
            guided, 20 reactive).
        seed: The GA's seed (default 0).
        chunk_size: Most genomes per lockstep batch (results do not depend on it).
        init: "expert" (default: the expert genome and perturbations of it) or "random".
        init_from: A GFS controller file whose genome seeds the first generation in the
            expert's place (a warm start: that genome, perturbations of it and random
            genomes); its universes must be the training's.
        penalties: ``NAME=VALUE`` changes of the fitness's penalty weights.
        guidance: ``NAME=VALUE`` changes of a guided run's `Guidance` (its plans' margin,
            the look-ahead, the lattice).
        run_guidance: ``NAME=VALUE`` changes of the steering that a guided run's controller
            file gets (`testbed.training.steering.run_guidance`: as trained, with the two
            run-time rules on where the training left them off).
        world: "known" (default: the generated maps as they are) or "orbital" (a guided
            run's maps each with the orbital world's rock field on its truth, the rocks under
            1.5 m off the prior it plans on, and a finite sensing range:
            `testbed.scenario.generate.orbital_doc`).
        rock_abundance: The orbital maps' rock abundance k (default 0.07).
        sensing_range_m: The orbital maps' sensing range in [m] (default 10).
        replanning: ``NAME=VALUE`` changes of how a guided run's episodes re-plan, or
            ``none`` (`testbed.training.steering.parse_replanning`: by default they re-plan on
            the orbital world, as the shipped re-planning controller does, and not on the
            known world).
        resume: Continue the run in this directory (only generations, stall and chunk_size
            may change).
        out: A new run's directory (default runs/default).
        progress: Show a progress bar on stderr.
    """

    mode: str | None = None
    maps: int | None = None
    map_size_m: float = 100.0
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
    init_from: Path | None = None
    penalties: tuple[str, ...] = ()
    guidance: tuple[str, ...] = ()
    run_guidance: tuple[str, ...] = ()
    world: str | None = None
    rock_abundance: float | None = None
    sensing_range_m: float | None = None
    replanning: tuple[str, ...] = ()
    resume: Path | None = None
    out: Path | None = None
    progress: bool = True


@dataclass(frozen=True)
class _Run:
    """A run's resolved settings: what the GA and the fitness are given.

    Attributes:
        stages: The curriculum: each stage's scenario indices (open to cluttered) and its
            bred generations; one stage of every scenario when there is no curriculum.
    """

    scenarios: list[Path]
    physics: str
    init: str
    penalties: Penalties
    config: GAConfig
    mode: str = "reactive"
    maps: tuple[int, ...] = ()
    guidance: Guidance | None = None
    map_cap: float | None = None
    stages: tuple[tuple[tuple[int, ...], int], ...] = field(default=())
    file_guidance: Guidance | None = None  # what its controller file steers with, if not that
    world: dict[str, Any] | None = None  # the orbital world of its maps: k and the range
    replanning: Replanning | None = None  # how its episodes re-plan (None: they do not)
    start: tuple[float, ...] | None = None  # a warm start's first genome (init "file")
    start_from: str | None = None  # the controller file it came from, as given

    def init_record(self) -> dict[str, Any]:
        """How the first generation was made, for run.json and controller.json."""
        if self.start is None:
            return {"init": self.init}
        return {"init": self.init, "init_from": self.start_from,
                "init_genome": list(self.start)}

    def steers(self) -> Guidance | None:
        """The guidance of the run's controller files (None: a reactive GFS)."""
        return self.file_guidance or self.guidance

    def stage_list(self) -> list[tuple[tuple[int, ...], int]]:
        """The stages, or one of everything."""
        return list(self.stages) or [(tuple(range(len(self.scenarios))),
                                      self.config.generations)]

    def record(self) -> dict[str, Any]:
        """What run.json and controller.json hold of the mode (empty for a reactive run)."""
        if self.mode == "reactive":
            return {}
        return {"mode": self.mode, "maps": list(self.maps), "map_cap": self.map_cap,
                "guidance": None if self.guidance is None else self.guidance.to_dict(),
                "run_guidance": None if self.file_guidance is None
                else self.file_guidance.to_dict(),
                "stages": [[list(i), g] for i, g in self.stages],
                "world": {"kind": "known"} if self.world is None else
                {"kind": "orbital", **self.world},
                "replanning": replanning_record(self.replanning)}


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
            flag = {"penalties": "penalty"}.get(given[0], given[0]).replace("_", "-")
            raise RunError(f"{settings.resume}: --{flag} cannot change a run being resumed "
                           f"(its settings are in {RUN_FILE})")
    run_dir: Path = settings.resume or settings.out or DEFAULT_OUT
    if resume and not (run_dir / RUN_FILE).exists():
        raise RunError(f"{run_dir}: no training run to resume (no {RUN_FILE})")
    prepare_out_dir(run_dir)
    with run_lock(run_dir):
        run = _resumed(settings, run_dir / RUN_FILE) if resume else _new(settings, run_dir)
        return _train_locked(settings, run, run_dir, resume)


def _new(settings: TrainSettings, run_dir: Path) -> _Run:
    """A new run's settings, with the defaults filled in and every scenario checked."""
    if (run_dir / RUN_FILE).exists():
        raise RunError(f"{run_dir}: already holds a training run: continue it with "
                       f"--resume {run_dir}, or choose another --out")
    mode = settings.mode or "guided"
    if mode not in MODES:
        raise SettingError(f"--mode {mode!r}: expected one of {', '.join(MODES)}")
    guided = mode == "guided"
    physics = settings.physics or "mujoco"
    n_maps = settings.maps if settings.maps is not None else (
        GUIDED_MAPS if guided and not settings.scenarios else 0)
    if n_maps and not guided:
        raise SettingError("--maps trains a guided GFS (--mode guided); a reactive run trains "
                           "on --scenario")
    given = list(settings.scenarios or ([] if guided else _repo.default_training()))
    for p in given:
        load_scenario(p)  # validate early, with a clear message
    if not given and not n_maps:
        raise SettingError("nothing to train on: --maps 0 and no --scenario")
    penalties = parse_penalties(settings.penalties)
    init, start, start_from = first_genome(settings.init, settings.init_from)
    if penalties.energy_per_kj > 0 and physics == "kinematic":
        raise SettingError("--penalty energy_per_kj needs --physics mujoco (the kinematic "
                           "model has no actuator work)")
    defaults = (GUIDED_POPULATION, GUIDED_GENERATIONS, GUIDED_STALL) if guided else (64, 100, 20)
    try:
        config = GAConfig(
            population=defaults[0] if settings.population is None else settings.population,
            generations=defaults[1] if settings.generations is None else settings.generations,
            stall_generations=defaults[2] if settings.stall is None else settings.stall,
            seed=0 if settings.seed is None else settings.seed,
            chunk_size=(GAConfig.chunk_size if settings.chunk_size is None
                        else settings.chunk_size))
    except ValueError as exc:
        raise SettingError(str(exc)) from None
    guidance = parse_guidance(settings.guidance)
    if not guided:
        for flag, asked in (("guidance", settings.guidance), ("run-guidance",
                                                              settings.run_guidance),
                            ("penalty tracking_per_m", penalties.tracking_per_m > 0),
                            ("world orbital", settings.world not in (None, "known")),
                            ("replanning", settings.replanning)):
            if asked:
                raise SettingError(f"--{flag} is for a guided run (--mode guided)")
        return _Run(given, physics, init, penalties, config, start=start, start_from=start_from)
    steers = run_guidance(guidance, settings.run_guidance)  # refused before any map is made
    from testbed.scenario.generate import TRAINING_SEED, write_training_maps

    world = orbital_maps(settings.world or "known", settings.rock_abundance,
                         settings.sensing_range_m)
    replanning = parse_replanning(settings.replanning, world is not None)
    if not (math.isfinite(settings.map_size_m) and settings.map_size_m >= 20):
        raise SettingError(f"--map-size {settings.map_size_m:g}: must be at least 20 m")
    seeds = admitted_seeds(TRAINING_SEED, n_maps, settings.map_size_m, world)
    scenarios = given + write_training_maps(
        seeds, run_dir / MAPS_DIR, settings.map_size_m,
        None if world is None else (world["rock_abundance"], world["sensing_range_m"]))
    # built once: the training's objective finds these worlds in its per-process cache
    worlds = TrainingObjective(scenario_paths(scenarios), physics=physics).worlds()
    share = [float(w.tmap.obstacles.mean()) for w in worlds]
    return _Run(scenarios, physics, init, penalties, config, mode,
                seeds, guidance, MAP_CAP, curriculum(share, config.generations), steers, world,
                replanning, start, start_from)


def _guidance_of(stored: dict[str, Any], key: str) -> Guidance | None:
    """A guidance that run.json records under ``key``, or None where it has none."""
    return None if stored.get(key) is None else Guidance.from_dict(stored[key])


def _resumed(settings: TrainSettings, settings_path: Path) -> _Run:
    """The saved run's settings (with the stopping rules and the chunk size that a resume may
    change), after checking its scenario files are unchanged."""
    try:
        saved = json.loads(settings_path.read_text())
        stored = saved["settings"]
        scenarios = [Path(p) for p in stored["scenarios"]]
        physics, init = stored["physics"], stored.get("init", "expert")
        start = recorded_start(stored)
        penalties = Penalties.recorded(stored.get("penalties", {}))
        mode = stored.get("mode", "reactive")
        if mode not in MODES:
            raise ValueError(f"mode {mode!r} is not known")
        guidance = _guidance_of(stored, "guidance")
        map_cap = None if stored.get("map_cap") is None else float(stored["map_cap"])
        # a run begun before the run-time rules writes its file as trained, as it would have
        steers = _guidance_of(stored, "run_guidance")
        kept = stored.get("world") or {"kind": "known"}
        world = None if kept.get("kind", "known") == "known" else {
            "rock_abundance": float(kept["rock_abundance"]),
            "sensing_range_m": float(kept["sensing_range_m"])}
        replanning = None if stored.get("replanning") is None else replanning_of(
            stored["replanning"])
        stages = tuple((tuple(int(i) for i in idx), int(g))
                       for idx, g in stored.get("stages", []))
        if any(not idx or min(idx) < 0 or max(idx) >= len(stored["scenarios"])
               for idx, _ in stages):
            raise ValueError("a curriculum stage names a scenario the run does not have")
        hashes = stored.get("scenario_sha256")
        config = GAConfig(**{**saved["ga"], **{k: v for k, v in (
            ("generations", settings.generations), ("stall_generations", settings.stall),
            ("chunk_size", settings.chunk_size)) if v is not None}})
        if not scenarios:
            raise ValueError("no scenarios")
        if physics not in BACKENDS or init not in (*INITS, WARM_START):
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
    if stages:  # the earlier stages keep their generations, the last one takes the rest
        done = sum(g for _, g in stages[:-1])
        stages = (*stages[:-1], (stages[-1][0], max(0, config.generations - done)))
    return _Run(scenarios, physics, init, penalties, config, mode,
                tuple(int(v) for v in stored.get("maps", [])), guidance, map_cap, stages,
                steers, world, replanning, start, stored.get("init_from"))


def _objective(run: _Run, run_dir: Path, indices: tuple[int, ...]) -> TrainingObjective:
    """The fitness of a stage: its scenarios, guided and per map when the run is."""
    per_map = run.guidance is not None or run.map_cap is not None
    return TrainingObjective(scenario_paths([run.scenarios[i] for i in indices]),
                             physics=run.physics, penalties=run.penalties,
                             guidance=run.guidance, map_cap=run.map_cap,
                             replanning=run.replanning,
                             guides=str(run_dir / GUIDES_FILE) if per_map else None)


def _train_locked(settings: TrainSettings, run: _Run, run_dir: Path, resume: bool) -> Path:
    from testbed.control.genome import N_GENES, initial_population
    from testbed.training.progress import Progress

    stages = run.stage_list()
    whole = _objective(run, run_dir, tuple(range(len(run.scenarios))))
    worlds = whole.worlds()  # every scenario builds, before the run is recorded or any episode
    if whole.guides is not None and not (run_dir / GUIDES_FILE).exists():
        write_guides(worlds, run.guidance or Guidance(), whole.scenarios, run_dir / GUIDES_FILE)
    if not resume:
        atomic_write_json(run_dir / RUN_FILE, {"settings": {
            "scenarios": [str(p.resolve()) for p in run.scenarios], "physics": run.physics,
            **run.init_record(), "scenario_sha256": [_repo.file_sha256(p) for p in run.scenarios],
            "penalties": asdict(run.penalties), **run.record()}, "ga": run.config.__dict__})
    t0 = time.perf_counter()
    step_s0 = PHYSICS_SEEN["seconds"]
    # on resume the checkpoint's population wins; without a checkpoint yet, the run
    # starts again from the first generation it was set up with
    init = initial_population(run.config.population, run.config.seed,
                              seeded=run.init != "random",
                              start=run.start)
    with make_executor(settings.executor, settings.workers) as executor:
        workers = executor.n_workers
        for k, (indices, generations) in enumerate(stages):
            where = run_dir if len(stages) == 1 else run_dir / f"stage-{k + 1}"
            objective = _objective(run, run_dir, indices)
            desc = "training" if len(stages) == 1 else f"stage {k + 1}/{len(stages)}"
            progress = (Progress(generations, desc=desc) if settings.progress else None)
            try:
                # a later stage resumes too: a finished one returns at once, a fresh one starts
                result = run_ga(replace(run.config, generations=generations), N_GENES,
                                objective, executor=executor, run_dir=where,
                                resume=resume or k > 0, initial_population=init,
                                on_generation=progress)
            finally:
                if progress is not None:
                    progress.close()
            init = result.population
            if len(stages) > 1:
                stage_outputs(run, result, objective, where)
    wall = time.perf_counter() - t0
    # the evaluations bring their mj_step time back from wherever they ran
    physics_s = PHYSICS_SEEN["seconds"] - step_s0 if run.physics == "mujoco" else None
    return write_outputs(run, result, objective, run_dir, wall, physics_s, workers)


__all__ = ["DEFAULT_OUT", "INITS", "MODES", "RUN_FILE", "TrainSettings", "parse_penalties", "train"]
