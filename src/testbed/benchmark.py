"""CLI: ``python -m testbed.benchmark``: controllers and the planner on many maps, in MuJoCo."""

from __future__ import annotations

import argparse
import os
import sys

from testbed._cli import (
    ArgParser,
    add_fault_options,
    add_scenario_option,
    fraction,
    int_at_least,
    path_arg,
    positive_float,
    progress_bar,
    run_cli,
)
from testbed.sim.physics import BACKENDS
from testbed.training.executors import EXECUTOR_NAMES

_GUIDED_FILE = "controller_guided.json"  # a planner-guided GFS, when models/ ships one


def _controller(text: str) -> tuple[str, str]:
    """An argparse type: ``NAME=SOURCE``, with a factory's ``file.py`` made absolute."""
    from testbed.control.plugins import absolute

    name, sep, source = text.partition("=")
    if not sep or not name.strip() or not source.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=SOURCE (e.g. NAME=apf, "
                                         "NAME=FILE.json, NAME=module.path:factory)")
    return name.strip(), absolute(source.strip())


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.benchmark",
                  description="Controllers and the plan tracker on many generated maps, in "
                              "MuJoCo: success, path, energy, with confidence intervals.",
                  example="python -m testbed.benchmark --maps 10 --world orbital --out "
                          "runs/bench")
    p.add_argument("--maps", type=int_at_least(0), default=100,
                   help="generated maps (default 100; seeds from --seed on)")
    p.add_argument("--seed", type=int_at_least(0), default=5000, help="the first map's seed")
    p.add_argument("--map-size", type=positive_float, default=100.0, metavar="METRES",
                   help="side of the generated maps (their relief and distances scale with it; "
                        "default 100)")
    p.add_argument("--world", choices=("known", "orbital"), default="known",
                   help="known: the generated maps as they are (the team knows the truth); "
                        "orbital: each with a rock field on its truth whose rocks under 1.5 m "
                        "are missing from the prior map the team plans on, and a finite "
                        "sensing range (scenario files run as they are either way)")
    p.add_argument("--rock-abundance", type=fraction, default=None, metavar="K",
                   help="the orbital world's rock abundance, the rocks' share of the ground "
                        "(Golombek & Rapp's k, in [0, 1]; default 0.07)")
    p.add_argument("--sensing-range", type=positive_float, default=None, metavar="METRES",
                   help="the orbital world's sensing range of each robot (default 10)")
    add_scenario_option(p, "they count as maps too")
    p.add_argument("--controller", type=_controller, action="append", default=[],
                   metavar="NAME=SOURCE",
                   help="a controller to run (repeatable; SOURCE as --controller elsewhere: a "
                        "controller file, a built-in (apf, gfs-reactive, gfs-guided) or a "
                        "factory module.path:NAME or file.py:NAME; or guided:FILE, that GFS "
                        "steered along each map's plan; default: gfs-reactive (models/"
                        "controller.json), gfs-guided (models/controller_guided.json, or the "
                        "reactive one guided) and apf)")
    p.add_argument("--physics", choices=BACKENDS, default="mujoco",
                   help="the simulator: MuJoCo, or the kinematic stand-in (no terrain "
                        "contact; fast, for tests)")
    p.add_argument("--executor", choices=EXECUTOR_NAMES, default="serial",
                   help="where episodes run: this process, worker processes or Ray")
    p.add_argument("--workers", type=int_at_least(1), default=None,
                   help="worker processes (process, ray; default: one per CPU)")
    p.add_argument("--chunk", type=int_at_least(1), default=8, help="maps per lockstep batch")
    add_fault_options(p, seed=False)  # its draws come from --seed and each map's name
    p.add_argument("--team", type=path_arg, default=None, metavar="SCENARIO",
                   help="give the generated maps this scenario file's team: its box and its "
                        "robots' places on it (e.g. scenarios/eight-robots.toml)")
    p.add_argument("--plan-cache", type=path_arg, default=None, metavar="DIR",
                   help="keep plans in DIR and reuse them in later runs on the same maps and "
                        "tasks (the results are the same; testbed.planning.store)")
    p.add_argument("--out", type=path_arg, required=True, help="output directory (a rerun "
                   "with the same settings resumes)")
    args = p.parse_args(argv)

    def body() -> int:
        from testbed import _repo
        from testbed._io import prepare_out_dir
        from testbed.control.files import load_controller
        from testbed.errors import TestbedError
        from testbed.results.benchmark import (
            GUIDED,
            PLANNER,
            PLANNER_PRIOR,
            BenchmarkSettings,
            as_guided,
            run_benchmark,
        )
        from testbed.scenario.generate import ORBITAL_ABUNDANCE, ORBITAL_RANGE_M
        from testbed.scenario.spec import LimitsSpec
        from testbed.sim.world import load_world
        from testbed.training.executors import make_executor

        controllers = list(args.controller)
        if not controllers:
            reactive = str(_repo.models_dir() / "controller.json")
            guided = _repo.models_dir() / _GUIDED_FILE
            controllers = [("gfs-reactive", reactive),
                           ("gfs-guided", GUIDED + str(guided if guided.exists() else reactive)),
                           ("apf", "apf")]
        names = [n for n, _ in controllers]
        if len(set(names)) != len(names) or {PLANNER, PLANNER_PRIOR, "map"} & set(names):
            raise TestbedError(f"--controller names must differ and not be '{PLANNER}', "
                               f"'{PLANNER_PRIOR}' or 'map', got {', '.join(names)}")
        orbital = args.world == "orbital"
        if not orbital and (args.rock_abundance, args.sensing_range) != (None, None):
            raise TestbedError("--rock-abundance and --sensing-range need --world orbital")
        sensing = ORBITAL_RANGE_M if args.sensing_range is None else args.sensing_range
        threshold = LimitsSpec().collision_threshold_m  # the generated maps' threshold
        if sensing <= threshold:
            raise TestbedError(f"--sensing-range ({sensing:g} m) must exceed the generated "
                               f"maps' collision threshold ({threshold:g} m)")
        for _, source in controllers:  # every file loads, before any episode
            as_guided(load_controller(source.removeprefix(GUIDED))[0], source.startswith(GUIDED))
        scenarios = tuple(str(s.resolve()) for s in args.scenario or ())
        team = None if args.team is None else str(args.team.resolve())
        for s in (*scenarios, *([team] if team else [])):
            load_world(s)  # and every scenario builds
        if args.maps == 0 and not scenarios:
            raise TestbedError("nothing to run: --maps 0 and no --scenario")
        prepare_out_dir(args.out)
        if args.plan_cache is not None:  # workers inherit it
            from testbed.planning import store

            os.environ[store.ENV] = str(args.plan_cache.resolve())
        settings = BenchmarkSettings(maps=args.maps, seed=args.seed, scenarios=scenarios,
                                     controllers=tuple(controllers), physics=args.physics,
                                     chunk=args.chunk, map_size_m=args.map_size,
                                     fault=None if args.fault is None else args.fault.label(),
                                     team=team, world=args.world,
                                     rock_abundance=ORBITAL_ABUNDANCE if args.rock_abundance
                                     is None else args.rock_abundance,
                                     sensing_range_m=sensing)
        bar = progress_bar(0, "maps")

        def progress(rows: list[dict], total: int) -> None:
            bar.total = total
            bar.update(sum(r["controller"] == "map" for r in rows) - bar.n)
            rates = []
            for name in [*names, *settings.planner_rows()]:
                mine = [r for r in rows if r["controller"] == name]
                if mine:
                    rates.append(f"{name} {sum(r['success'] for r in mine) / len(mine):.2f}")
            bar.set_postfix_str(" ".join(rates))

        with make_executor(args.executor, args.workers) as executor:
            run_benchmark(settings, args.out, executor, progress)
        bar.close()
        print((args.out / "summary.md").read_text())
        print(f"wrote {args.out / 'benchmark.json'}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
