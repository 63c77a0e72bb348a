"""CLI: ``python -m testbed.train``: tune the fuzzy controllers with a GA, episodes in the loop."""

from __future__ import annotations

import json
import signal
import sys

from testbed._cli import (
    SCENARIO_HELP,
    ArgParser,
    fraction,
    int_at_least,
    path_arg,
    positive_float,
    run_cli,
    scenario_argument,
)
from testbed._repo import DEFAULT_TRAINING
from testbed.sim.physics import BACKENDS
from testbed.training.executors import EXECUTOR_NAMES

_INITS = ("expert", "random")  # testbed.training.run.INITS (a test checks they agree)
_MODES = ("guided", "reactive")  # testbed.training.run.MODES (a test checks they agree)
_CHUNK_SIZE = 128  # testbed.training.ga.config.GAConfig.chunk_size (a test checks they agree)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _parser() -> ArgParser:
    p = ArgParser(prog="python -m testbed.train",
                  description="Tune the fuzzy controllers with a genetic algorithm, MuJoCo "
                              "episodes in the loop; checkpoints and resumes.",
                  example="python -m testbed.train --maps 4 --generations 2 --population 6 "
                          "--out runs/quick")
    p.add_argument("--mode", choices=_MODES, default=None,
                   help="guided (default): a planner-guided GFS on generated maps, per-map "
                        "fitness, open-to-cluttered curriculum; reactive: the paper's GFS on "
                        "the paper's scenarios")
    p.add_argument("--maps", type=int_at_least(0), default=None,
                   help="generated training maps of a guided run (default 20 without "
                        "--scenario; seeds 20000 on, apart from the benchmark's)")
    p.add_argument("--map-size", type=positive_float, default=100.0, metavar="METRES",
                   help="side of the generated training maps")
    p.add_argument("--scenario", "--scenarios", dest="scenario", nargs="+", action="extend",
                   type=scenario_argument, metavar="S",
                   help=f"{SCENARIO_HELP} (reactive default: {' '.join(DEFAULT_TRAINING)}; "
                        "guided: they count with --maps)")
    p.add_argument("--physics", choices=BACKENDS, default=None,
                   help="the simulator (default mujoco)")
    p.add_argument("--executor", choices=EXECUTOR_NAMES, default="serial",
                   help="where episodes run: this process, worker processes or Ray")
    p.add_argument("--workers", type=int_at_least(1), default=None,
                   help="worker processes (process, ray)")
    p.add_argument("--population", type=int_at_least(2), default=None,
                   help="default 32 guided, 64 reactive")
    p.add_argument("--generations", type=int_at_least(0), default=None,
                   help="over all curriculum stages (default 20 guided, 100 reactive)")
    p.add_argument("--stall", type=int_at_least(1), default=None,
                   help="stop a stage after this many generations without improvement "
                        "(default 8 guided, 20 reactive)")
    p.add_argument("--seed", type=int_at_least(0), default=None,
                   help="the GA's seed (default 0)")
    p.add_argument("--chunk", "--chunk-size", dest="chunk_size", type=int_at_least(1), default=None,
                   help="most genomes per lockstep batch (memory bound; a generation is split "
                        "into at least one batch per worker; results do not depend on it; "
                        f"default {_CHUNK_SIZE})")
    p.add_argument("--init", choices=_INITS, default=None,
                   help="first generation: the expert genome, perturbations of it and random "
                        "genomes (default), or all random")
    p.add_argument("--init-from", default=None, metavar="CONTROLLER",
                   help="a warm start: the first generation from this GFS controller file's "
                        "genome (or a built-in, e.g. gfs-guided), perturbations of it and "
                        "random genomes, in the expert genome's place")
    p.add_argument("--penalty", action="append", default=[], metavar="NAME=VALUE",
                   help="change a fitness penalty weight (repeatable; e.g. "
                        "clearance_margin_m=0.25; see testbed.training.fitness.Penalties)")
    p.add_argument("--guidance", action="append", default=[], metavar="NAME=VALUE",
                   help="change a guided run's guidance (repeatable; e.g. "
                        "lookahead_clearance_m=2, heed_below_plan_m=0.05, "
                        "lookahead_on_plan=true; see testbed.planning.guide.Guidance)")
    p.add_argument("--run-guidance", action="append", default=[], metavar="NAME=VALUE",
                   help="change how the controller file a guided run writes steers "
                        "(repeatable; lookahead_m, lookahead_clearance_m, heed_below_plan_m, "
                        "heed_within_m, lookahead_on_plan, rigid, share_avoidance); by "
                        "default it steers as trained, with the run-time rules "
                        "heed_below_plan_m=0.05, lookahead_on_plan=true, rigid=true and "
                        "share_avoidance=true where the training left them off "
                        "(testbed.training.steering)")
    p.add_argument("--world", choices=("known", "orbital"), default=None,
                   help="known: the generated maps as they are; orbital: each with the "
                        "benchmark's orbital rock field on its truth (the rocks under 1.5 m "
                        "off the prior the plans are made on) and a finite sensing range "
                        "(default: known)")
    p.add_argument("--rock-abundance", type=fraction, default=None, metavar="K",
                   help="the orbital maps' rock abundance (Golombek & Rapp's k; default 0.07)")
    p.add_argument("--sensing-range", type=positive_float, default=None, metavar="METRES",
                   help="the orbital maps' sensing range of each robot (default 10)")
    p.add_argument("--replanning", action="append", default=[], metavar="NAME=VALUE",
                   help="change how a guided run's episodes re-plan as their robots learn the "
                        "ground (repeatable; e.g. clearance_extra_m=0.3; see "
                        "testbed.control.replanning.Replanning), or none: not at all; by "
                        "default they re-plan on the orbital world, as the shipped re-planning "
                        "controller does (clearance_extra_m=0.2, bump_widen_m=0.5), and the "
                        "controller file re-plans too; on the orbital world only maps with a "
                        "way for the team (the benchmark's yardstick plan) are trained on")
    p.add_argument("--resume", type=path_arg, default=None, metavar="RUN_DIR",
                   help="continue the run in RUN_DIR (with its own settings; --generations, "
                        "--stall and --chunk may change)")
    p.add_argument("--out", type=path_arg, default=None, metavar="RUN_DIR",
                   help="a new run's directory (default runs/default; it must not hold a "
                        "run already)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = _parser().parse_args(argv)

    def body() -> int:
        from testbed.training.run import TrainSettings, train

        settings = TrainSettings(
            mode=args.mode, maps=args.maps, map_size_m=args.map_size,
            scenarios=tuple(args.scenario) if args.scenario else None,
            physics=args.physics, executor=args.executor, workers=args.workers,
            population=args.population, generations=args.generations, stall=args.stall,
            seed=args.seed, chunk_size=args.chunk_size, init=args.init,
            init_from=args.init_from,
            penalties=tuple(args.penalty), guidance=tuple(args.guidance),
            run_guidance=tuple(args.run_guidance), world=args.world,
            rock_abundance=args.rock_abundance, sensing_range_m=args.sensing_range,
            replanning=tuple(args.replanning), resume=args.resume,
            out=args.out)
        # a polite kill (SIGTERM, as from a cluster's scheduler) stops like Ctrl-C: the workers
        # are shut down and the last checkpoint stays valid
        previous = signal.signal(signal.SIGTERM, _interrupt)
        try:
            path = train(settings)
        finally:
            signal.signal(signal.SIGTERM, previous)
        doc = json.loads(path.read_text())
        per_map = bool(doc["training"].get("map_cap"))
        unit, digits = ("plan lengths", 3) if per_map else ("m", 2)
        print(f"best fitness {doc['fitness']:.{digits}f} {unit}; terms "
              + ", ".join(f"{k} {v:.{digits}f}" for k, v in doc["fitness_terms"].items() if v))
        tr = doc["training"]
        wall, step = tr["wall_s_this_session"], tr["mj_step_s_this_session"]
        workers = tr.get("workers_this_session", 1)
        note = ""
        if step and workers == 1:
            note = f", mj_step {step:.0f} s, wall / mj_step {wall / step:.2f}"
        elif step:  # the workers' mj_step time adds up: compare it with their time
            note = (f", mj_step {step:.0f} s in {workers} workers, wall x workers / mj_step "
                    f"{wall * workers / step:.2f}")
        print(f"training wall {wall:.0f} s{note}")
        print(f"wrote {path}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
