"""Random solvable transport scenarios on fBm maps; CLI: ``python -m testbed.generate``."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbed.cli import ArgParser, finite_float, int_at_least, path_arg, prepare_out_dir, run_cli
from testbed.errors import TestbedError
from testbed.reachability import ScenarioCheck, check_scenario_map
from testbed.scenario import LimitsSpec, ObjectSpec, TraversabilitySpec, parse_scenario
from testbed.scenario_toml import to_toml
from testbed.world import Pose2D, World, box_corners, build_world


@dataclass(frozen=True)
class GeneratorSpec:
    """How scenarios are drawn. The defaults are the paper test map's terrain statistics.

    Attributes:
        size_m: Side of the square map in [m].
        resolution_m: Grid spacing in [m].
        hurst: fBm Hurst exponent.
        relief_m: fBm peak-to-peak relief over the whole map in [m] (a smaller map needs
            less for the same slopes).
        cutoff_m: Shortest fBm wavelength in [m].
        min_distance_m: Smallest start-to-target distance of the team's centre in [m].
        margin_m: Smallest distance of a centre from the map edge in [m].
        clearance_m: Smallest robot-to-obstacle distance at the start and target in [m].
        blocked: Accept only scenarios where some robot's straight path comes within the
            collision threshold of an obstacle (as the paper's test scenarios), so that every
            episode tests obstacle avoidance.
        max_time_s: Episode time limit in [s].
        max_tries: Draws per scenario before giving up.
    """

    size_m: float = 100.0
    resolution_m: float = 0.5
    hurst: float = 0.8
    relief_m: float = 1.2
    cutoff_m: float = 8.0
    min_distance_m: float = 60.0
    margin_m: float = 8.0
    clearance_m: float = 1.5
    blocked: bool = True
    max_time_s: float = 200.0
    max_tries: int = 100

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        if self.size_m <= 0 or self.resolution_m <= 0 or self.margin_m < 2:
            raise ValueError("size_m and resolution_m must be positive and margin_m >= 2")
        if not 0.0 < self.hurst < 1.0:
            raise ValueError(f"hurst must be in (0, 1), got {self.hurst:g}")
        if self.relief_m < 0 or self.cutoff_m < 0 or self.clearance_m < 0:
            raise ValueError("relief_m, cutoff_m and clearance_m must be >= 0")
        span = math.sqrt(2.0) * (self.size_m - 2 * self.margin_m)
        if not 0 < self.min_distance_m < span:
            raise ValueError(f"min_distance_m must be in (0, {max(span, 0.0):.1f}) for this map "
                             "and margin")
        if self.max_tries < 1 or self.max_time_s <= 0:
            raise ValueError("max_tries and max_time_s must be positive")


# the CLIs' options for the GeneratorSpec fields: --<field with dashes>
_OPTION_HELP = {
    "size_m": "side of the square map [m]",
    "resolution_m": "grid spacing [m]",
    "hurst": "fBm Hurst exponent, in (0, 1)",
    "relief_m": "fBm peak-to-peak relief over the map [m]",
    "cutoff_m": "shortest fBm wavelength [m]",
    "min_distance_m": "smallest start-to-target distance of the team's centre [m]",
    "margin_m": "smallest distance of the team's centre from the map edge [m]",
    "clearance_m": "smallest robot-to-obstacle distance at the start and target [m]",
    "max_time_s": "episode time limit [s]",
    "max_tries": "draws per scenario before giving up",
}


def add_generator_options(p: argparse.ArgumentParser) -> None:
    """Add an option for every `GeneratorSpec` field (``--size-m``, ..., ``--unblocked``)."""
    g = p.add_argument_group("generated maps", "how scenarios are drawn (defaults: the "
                             "statistics of the paper test map)")
    d = GeneratorSpec()
    for name, what in _OPTION_HELP.items():
        default = getattr(d, name)
        count = isinstance(default, int)
        g.add_argument("--" + name.replace("_", "-"), dest=f"gen_{name}", default=default,
                       type=int_at_least(1) if count else finite_float,
                       metavar="N" if count else "X",
                       help=f"{what} (default {default:g})")
    g.add_argument("--unblocked", dest="gen_unblocked", action="store_true",
                   help="also accept scenarios where driving straight does not collide")


def generator_spec(p: argparse.ArgumentParser, args: argparse.Namespace) -> GeneratorSpec:
    """The `GeneratorSpec` of options added by `add_generator_options`; a bad one is a usage
    error (one line, exit status 2)."""
    try:
        return GeneratorSpec(**{name: getattr(args, f"gen_{name}") for name in _OPTION_HELP},
                             blocked=not args.gen_unblocked)
    except ValueError as exc:
        p.error(f"generated maps: {exc}")


@dataclass(frozen=True)
class Generated:
    """One accepted scenario.

    Attributes:
        seed: The seed it was drawn from.
        world: Its built world (the scenario is ``world.scenario``).
        check: Its map check (clearance, corridor, shortest paths).
        tries: Draws it took.
        doc: The scenario document, as a scenario file's TOML parses
            (`testbed.scenario_toml.to_toml` writes it).
    """

    seed: int
    world: World
    check: ScenarioCheck
    tries: int
    doc: dict[str, Any] = field(repr=False, compare=False)


def _square(centre: np.ndarray, yaw: float) -> list[list[float]]:
    """The default object's corners (robot order of the paper's tables) about a centre."""
    pts = Pose2D(float(centre[0]), float(centre[1]), yaw).apply(box_corners(ObjectSpec().size_m))
    return [[round(float(x), 6), round(float(y), 6)] for x, y in pts]


def _draw(rng: np.random.Generator, spec: GeneratorSpec, name: str) -> dict:
    lo, hi = spec.margin_m, spec.size_m - spec.margin_m
    while True:
        a, b = rng.uniform(lo, hi, size=2), rng.uniform(lo, hi, size=2)
        if np.linalg.norm(b - a) >= spec.min_distance_m:
            break
    return {
        "name": name,
        "terrain": {"source": "fbm", "size_m": spec.size_m, "resolution_m": spec.resolution_m,
                    "seed": int(rng.integers(0, 2**31 - 1)), "hurst": spec.hurst,
                    "relief_m": spec.relief_m, "cutoff_m": spec.cutoff_m},
        "traversability": dict(TraversabilitySpec().__dict__),  # the paper's L and 3 deg
        "team": {"initial": _square(a, rng.uniform(0.0, math.pi / 2)),
                 "target": _square(b, rng.uniform(0.0, math.pi / 2))},
        "limits": {**LimitsSpec().__dict__, "max_time_s": spec.max_time_s},
    }


def generate(seed: int, spec: GeneratorSpec | None = None) -> Generated:
    """Draw scenarios from ``seed`` until one is solvable, and return it.

    A draw is an fBm map, a start and a target pose of the team (centres uniform on the map
    inside the margin and at least ``min_distance_m`` apart, yaws uniform). It is accepted when
    the robots fit the map's traversable cells (`build_world`), every robot has
    ``clearance_m`` at the start and the target, a collision-free corridor joins them
    (`check_scenario_map`), and (with ``blocked``) driving straight would collide. The same
    seed always gives the same scenario.

    Raises:
        TestbedError: If no draw in ``max_tries`` is accepted.
    """
    spec = spec or GeneratorSpec()
    rng = np.random.default_rng([int(seed), 0x5EED])
    last_error = None
    for tries in range(1, spec.max_tries + 1):
        doc = _draw(rng, spec, f"gen-{seed}")
        try:
            world = build_world(parse_scenario(doc, Path.cwd()))
        except TestbedError as exc:
            last_error = exc
            continue
        chk = check_scenario_map(world)
        if (chk.start_clearance_m >= spec.clearance_m and chk.goal_clearance_m >= spec.clearance_m
                and chk.corridor_exists and not math.isinf(chk.shortest_ratio)
                and (not spec.blocked or chk.straight_line_blocked(
                    world.scenario.limits.collision_threshold_m))):
            return Generated(seed=int(seed), world=world, check=chk, tries=tries, doc=doc)
    why = f" (the last draw: {last_error})" if last_error is not None else ""
    raise TestbedError(f"seed {seed}: no solvable scenario in {spec.max_tries} draws{why}")


def write_scenarios(first_seed: int, count: int, out: Path,
                    spec: GeneratorSpec | None = None) -> list[Path]:
    """Generate scenarios from seeds ``first_seed .. first_seed + count - 1`` and write each
    as ``out/gen-<seed>.toml``, a scenario file that loads back to the same world."""
    prepare_out_dir(out)
    paths = []
    for seed in range(first_seed, first_seed + count):
        g = generate(seed, spec)
        path = out / f"{g.doc['name']}.toml"
        path.write_text(to_toml(g.doc), encoding="utf-8")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.generate",
                  description="Write generated scenarios (fBm maps with the paper test map's "
                              "statistics, random solvable team poses) as scenario files, "
                              "e.g. for `python -m testbed.train --scenarios DIR/*.toml`.")
    p.add_argument("--seed", type=int_at_least(0), default=2000, help="seed of the first map")
    p.add_argument("--count", type=int_at_least(1), default=1, help="number of scenarios")
    p.add_argument("--out", type=path_arg, required=True, help="output directory")
    add_generator_options(p)
    args = p.parse_args(argv)
    spec = generator_spec(p, args)

    def body() -> int:
        for path in write_scenarios(args.seed, args.count, args.out, spec):
            print(f"wrote {path}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
