"""Random solvable transport scenarios on fBm maps (the benchmark's and training's maps)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbed._io import atomic_write_text, prepare_out_dir
from testbed.errors import TestbedError
from testbed.scenario.dump import to_toml
from testbed.scenario.load import parse_scenario
from testbed.scenario.reachability import ScenarioCheck, check_scenario_map
from testbed.scenario.spec import GeneratorSpec, LimitsSpec, ObjectSpec, TraversabilitySpec
from testbed.sim.layout import Pose2D, box_corners
from testbed.sim.world import World, build_world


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


def _placed(spec: GeneratorSpec, centre: np.ndarray, yaw: float) -> list[list[float]]:
    """The robots about a centre: on the spec's attach points, or on its box's corners (in
    the robot order of the paper's tables)."""
    held = spec.attach or spec.object_vertices
    body = np.array(held) if held else box_corners(spec.object_size_m)
    pts = Pose2D(float(centre[0]), float(centre[1]), yaw).apply(body)
    return [[round(float(x), 6), round(float(y), 6)] for x, y in pts]


def _draw(rng: np.random.Generator, spec: GeneratorSpec, name: str) -> dict:
    lo, hi = spec.margin_m, spec.size_m - spec.margin_m
    while True:
        a, b = rng.uniform(lo, hi, size=2), rng.uniform(lo, hi, size=2)
        if np.linalg.norm(b - a) >= spec.min_distance_m:
            break
    terrain = {"source": "fbm", "size_m": spec.size_m, "resolution_m": spec.resolution_m,
               "seed": int(rng.integers(0, 2**31 - 1)), "hurst": spec.hurst,
               "relief_m": spec.relief_m, "cutoff_m": spec.cutoff_m}
    yaw_a, yaw_b = rng.uniform(0.0, math.pi / 2), rng.uniform(0.0, math.pi / 2)
    if spec.turns_deg:  # drawn after the rest, so that specs without turns draw as before
        yaw_b = yaw_a + math.radians(spec.turns_deg[int(rng.integers(len(spec.turns_deg)))])
    doc = {
        "name": name,
        "terrain": terrain,
        "traversability": dict(TraversabilitySpec().__dict__),  # the paper's L and 3 deg
        "team": {"initial": _placed(spec, a, yaw_a), "target": _placed(spec, b, yaw_b)},
        "limits": {**LimitsSpec().__dict__, "max_time_s": spec.max_time_s},
    }
    if spec.attach:
        doc["team"]["attach"] = [list(p) for p in spec.attach]
    if spec.object_vertices:
        doc["object"] = {"vertices": [list(p) for p in spec.object_vertices],
                         "height_m": spec.object_size_m[2]}
    elif spec.object_size_m != ObjectSpec().size_m:
        doc["object"] = {"size_m": list(spec.object_size_m)}
    return doc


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


BENCHMARK_SEED = 5000  # the benchmark's first map (its maps: 5000, 5001, ...)
TRAINING_SEED = 20000  # the training maps' first seed, far from the benchmark's
TURNS_DEG = (0.0, 45.0, -45.0, 90.0, -90.0)


def varied_spec(seed: int, base: GeneratorSpec | None = None) -> GeneratorSpec:
    """A generator spec with its own terrain statistics and turns, drawn from ``seed``.

    Hurst exponent 0.78-0.90 and relief 1.1-1.8 m per 100 m of map (about 5-30% obstacles),
    the team turned by 0, +-45 or +-90 deg between start and target, at least half the map's
    side apart, and 3 s per metre of side to arrive (300 s on 100 m): a spread like that of
    maps users bring, for the benchmark and training. ``base`` gives the map's size and the
    rest.
    """
    base = base or GeneratorSpec()
    rng = np.random.default_rng([int(seed), 0xBE7C])
    scale = base.size_m / 100.0
    return dataclasses.replace(base, hurst=float(rng.uniform(0.78, 0.90)),
                               relief_m=float(rng.uniform(1.1, 1.8)) * scale,
                               min_distance_m=0.5 * base.size_m, max_time_s=3.0 * base.size_m,
                               turns_deg=TURNS_DEG)


def map_spec(seed: int, size_m: float = 100.0, team: TeamShape | None = None
             ) -> GeneratorSpec:
    """The spec of the benchmark's and the training's map ``seed``: `varied_spec` on a map
    of ``size_m`` (margin 8% of the side, at least 2 m; start and target at least half the
    side apart), for the default team or ``team``."""
    shape = team or TeamShape()
    return varied_spec(seed, GeneratorSpec(size_m=size_m, margin_m=max(2.0, 0.08 * size_m),
                                           min_distance_m=0.5 * size_m,
                                           object_size_m=shape.object_size_m,
                                           attach=shape.attach,
                                           object_vertices=shape.object_vertices))


@dataclass(frozen=True)
class TeamShape:
    """A team for generated maps: the box and where the robots hold it.

    Attributes:
        object_size_m: The box, (x, y, z) in [m] (a prism's extent and height).
        attach: Each robot's place in the box's frame in [m] (empty: the box's vertices).
        object_vertices: A prism's footprint instead of the box (`ObjectSpec.vertices`).
    """

    object_size_m: tuple[float, float, float] = (2.0, 2.0, 0.3)
    attach: tuple[tuple[float, float], ...] = ()
    object_vertices: tuple[tuple[float, float], ...] = ()

    @classmethod
    def of(cls, world: World) -> TeamShape:
        """The team of a scenario's world (its object and its robots' places on it)."""
        obj = world.scenario.object
        return cls(tuple(float(v) for v in obj.size_m),  # type: ignore[arg-type]
                   tuple((float(x), float(y)) for x, y in world.layout.offsets),
                   obj.vertices)


def write_training_maps(seeds: Sequence[int], out: Path, size_m: float = 100.0,
                        orbital: tuple[float, float] | None = None) -> list[Path]:
    """Generate the maps of ``seeds`` (`map_spec`) and write each as ``out/gen-<seed>.toml``
    (a file written before with the same content is kept); returns their paths in order.
    With ``orbital`` (the rock abundance and the sensing range [m]), each map is the orbital
    world's (`orbital_doc`: a rock field on its truth, the small rocks off its prior)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in seeds:
        g = generate(int(seed), map_spec(int(seed), size_m))
        doc = g.doc if orbital is None else orbital_doc(g.doc, int(seed), *orbital)
        path = out / f"{g.doc['name']}.toml"
        text = to_toml(doc)
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            atomic_write_text(path, text)
        paths.append(path)
    return paths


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


ORBITAL_ABUNDANCE = 0.07  # k of the orbital world's rocks (Spirit 0.05, Pathfinder 0.19) [-]
ORBITAL_DETECT_M = 1.5  # rocks of this diameter and more are on the orbital prior map [m]
ORBITAL_RANGE_M = 10.0  # each robot senses the true terrain within this distance [m]


def rock_seed(seed: int) -> int:
    """The seed of map ``seed``'s rock field (drawn from it, apart from its terrain's)."""
    return int(np.random.default_rng([int(seed), 0x50C5]).integers(0, 2**31 - 1))


def orbital_doc(doc: dict[str, Any], seed: int, abundance: float = ORBITAL_ABUNDANCE,
                range_m: float = ORBITAL_RANGE_M) -> dict[str, Any]:
    """A scenario document with a rock field on its ground truth and a finite sensing range.

    The rocks are Golombek & Rapp's (`testbed.terrain.rocks`): abundance ``abundance``, seed
    `rock_seed` of ``seed``, those under ORBITAL_DETECT_M off the prior map (which, with no
    [prior], is the truth before its rocks plus the rocks resolved from orbit).

    Args:
        doc: A scenario document (e.g. `Generated.doc`); it is not changed.
        seed: The map's seed.
        abundance: k, the rocks' total fractional area, in [0, 1].
        range_m: Each robot's sensing range in [m] (> the collision threshold).
    """
    terrain = {**doc["terrain"], "rocks": {"abundance": float(abundance),
                                           "seed": rock_seed(seed),
                                           "detect_m": ORBITAL_DETECT_M}}
    return {**doc, "terrain": terrain, "sensing": {"range_m": float(range_m)}}


def orbital_world(generated: Generated, abundance: float = ORBITAL_ABUNDANCE,
                  range_m: float = ORBITAL_RANGE_M) -> World:
    """A generated map's world with rocks on its truth and a finite sensing range
    (`orbital_doc`); its prior is the generated terrain with the rocks seen from orbit.

    Raises:
        ScenarioError: For an abundance outside [0, 1] or a range not above the threshold.
    """
    return build_world(parse_scenario(orbital_doc(generated.doc, generated.seed, abundance,
                                                  range_m), Path.cwd()))
