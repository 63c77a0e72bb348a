"""Scenario files: strict TOML loading into the dataclasses of `testbed.scenario.spec`."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from testbed.errors import ScenarioError, read_text_file
from testbed.scenario._fields import (
    check_keys,
    convex_polygon,
    file_path,
    folder_name,
    integer,
    number,
    pixel_window,
    points,
    string,
    table,
    vector,
)
from testbed.scenario.spec import (
    FbmSpec,
    Feature,
    LimitsSpec,
    MapSpec,
    ObjectSpec,
    RobotSpec,
    RockFieldSpec,
    Scenario,
    SensingSpec,
    SimulationSpec,
    TeamSpec,
    TerrainSpec,
    TraversabilitySpec,
)

MAX_SUBSTEPS = 10_000  # physics steps per control step
MAX_SETTLE_STEPS = 1_000_000  # physics steps of the settling phase
MAX_CONTROL_STEPS = 200_000  # control steps of one episode (its history is kept in memory)
_TERRAIN_SOURCES = ("fbm", "features", "file", "dem")
_FEATURE_SHAPES = ("disc", "rect")


def output_names(names: list[str]) -> list[str]:
    """Folder names for several scenarios' outputs: their names, each prefixed with its
    position ("01-", "02-", ...) if two names are the same."""
    if len(set(names)) == len(names):
        return list(names)
    return [f"{i + 1:02d}-{n}" for i, n in enumerate(names)]


# --- sections ---------------------------------------------------------------------------------

_OPTIONAL_SECTIONS = {"description", "object", "robot", "simulation", "team", "limits", "prior",
                      "sensing"}


def _parse_fbm(table: dict[str, Any], where: str) -> FbmSpec:
    hurst = number(table, "hurst", where)
    if not 0.0 < hurst < 1.0:
        raise ScenarioError(f"{where}.hurst must be in (0, 1), got {hurst:g}")
    return FbmSpec(
        seed=integer(table, "seed", where, minimum=0),
        hurst=hurst,
        relief_m=number(table, "relief_m", where, nonnegative=True),
        cutoff_m=number(table, "cutoff_m", where, default=0.0, nonnegative=True),
    )


def _parse_feature(table: Any, where: str) -> Feature:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    shape = string(table, "shape", where, choices=_FEATURE_SHAPES)
    if shape == "disc":
        check_keys(table, where, {"shape", "center", "radius", "height_m"}, {"flank_m"})
        radius = number(table, "radius", where, positive=True)
        size: tuple[float, float] = (0.0, 0.0)
        yaw = 0.0
    else:
        check_keys(table, where, {"shape", "center", "size", "height_m"}, {"flank_m", "yaw_deg"})
        radius = 0.0
        size = vector(table, "size", where, 2, positive=True)  # type: ignore[assignment]
        yaw = number(table, "yaw_deg", where, default=0.0)
    return Feature(
        shape=shape,
        center=vector(table, "center", where, 2),  # type: ignore[arg-type]
        height_m=number(table, "height_m", where),
        radius_m=radius,
        size_m=size,
        yaw_deg=yaw,
        flank_m=number(table, "flank_m", where, default=1.5, positive=True),
    )


def _parse_terrain(table: dict[str, Any], base_dir: Path, where: str = "[terrain]"
                   ) -> TerrainSpec:
    """[terrain] (the ground truth, which may have [terrain.rocks]) or [prior] (a map)."""
    truth = where == "[terrain]"
    rocks = _parse_rocks(table["rocks"]) if truth and "rocks" in table else None
    more = {"rocks"} if truth else set()
    source = string(table, "source", where, choices=_TERRAIN_SOURCES)
    if source == "fbm":
        check_keys(table, where, {"source", "size_m", "resolution_m", "seed", "hurst",
                                   "relief_m"}, {"cutoff_m"} | more)
        return TerrainSpec(
            source=source,
            size_m=vector(table, "size_m", where, 2, positive=True),  # type: ignore[arg-type]
            resolution_m=number(table, "resolution_m", where, positive=True),
            fbm=_parse_fbm(table, where), rocks=rocks,
        )
    if source == "features":
        check_keys(table, where, {"source", "size_m", "resolution_m"},
                   {"base", "features"} | more)
        base = table.get("base", "flat")
        fbm = None
        if isinstance(base, dict):
            check_keys(base, f"{where}.base", {"kind"}, {"seed", "hurst", "relief_m", "cutoff_m"})
            kind = string(base, "kind", f"{where}.base", choices=("flat", "fbm"))
            if kind == "fbm":
                fbm = _parse_fbm(base, f"{where}.base")
        elif base != "flat":
            raise ScenarioError(f"{where}.base must be \"flat\" or a table with kind = \"fbm\"")
        raw = table.get("features", [])
        arrays = f"[[{where[1:-1]}.features]]"
        if not isinstance(raw, list):
            raise ScenarioError(f"{where}.features must be an array of tables {arrays}")
        features = tuple(_parse_feature(f, f"{arrays} #{i + 1}") for i, f in enumerate(raw))
        return TerrainSpec(
            source=source,
            size_m=vector(table, "size_m", where, 2, positive=True),  # type: ignore[arg-type]
            resolution_m=number(table, "resolution_m", where, positive=True),
            fbm=fbm, features=features, rocks=rocks,
        )
    if source == "file":
        check_keys(table, where, {"source", "path", "resolution_m"}, more)
        return TerrainSpec(
            source=source,
            resolution_m=number(table, "resolution_m", where, positive=True),
            path=file_path(table, "path", where, base_dir), rocks=rocks,
        )
    check_keys(table, where, {"source", "path"}, {"window", "band"} | more)
    return TerrainSpec(
        source=source,
        path=file_path(table, "path", where, base_dir),
        window=pixel_window(table, "window", where),
        band=integer(table, "band", where, default=1, minimum=1), rocks=rocks,
    )


def _parse_rocks(rocks_t: Any) -> RockFieldSpec:
    where = "[terrain.rocks]"
    if not isinstance(rocks_t, dict):
        raise ScenarioError(f"{where} must be a table, got {type(rocks_t).__name__}")
    check_keys(rocks_t, where, {"abundance", "seed"},
               {"diameter_m", "height_ratio", "detect_m"})
    d = RockFieldSpec(0.0, 0)
    k = number(rocks_t, "abundance", where, nonnegative=True)
    if k > 1:
        raise ScenarioError(f"{where}.abundance is a fraction of the area, in [0, 1], got {k:g}")
    lo, hi = vector(rocks_t, "diameter_m", where, 2, d.diameter_m, positive=True)
    if not lo < hi:
        raise ScenarioError(f"{where}.diameter_m = [{lo:g}, {hi:g}] is an empty range (it "
                            "needs 0 < min < max)")
    return RockFieldSpec(
        abundance=k, seed=integer(rocks_t, "seed", where, minimum=0), diameter_m=(lo, hi),
        height_ratio=number(rocks_t, "height_ratio", where, d.height_ratio, positive=True),
        detect_m=number(rocks_t, "detect_m", where, d.detect_m, nonnegative=True))


def _parse_maps(data: dict[str, Any], base_dir: Path
                ) -> tuple[TerrainSpec, TerrainSpec | None, SensingSpec]:
    """[terrain] (the truth), [prior] (a map of it, or None) and [sensing]."""
    terrain = _parse_terrain(table(data, "terrain", "scenario"), base_dir)
    prior_t = table(data, "prior", "scenario", required=False)
    prior = _parse_terrain(prior_t, base_dir, "[prior]") if "prior" in data else None
    sens_t = table(data, "sensing", "scenario", required=False)
    check_keys(sens_t, "[sensing]", set(), {"range_m"})
    sensing = SensingSpec(number(sens_t, "range_m", "[sensing]", SensingSpec().range_m,
                                 positive=True))
    return terrain, prior, sensing


def _parse_team(data: dict[str, Any]) -> TeamSpec:
    team_t = table(data, "team", "scenario")
    check_keys(team_t, "[team]", {"initial", "target"}, {"attach"})
    initial = points(team_t, "initial", "[team]")
    target = points(team_t, "target", "[team]")
    attach = points(team_t, "attach", "[team]") if "attach" in team_t else None
    if initial.shape != target.shape:
        raise ScenarioError(f"[team]: initial has {initial.shape[0]} robots but target has "
                            f"{target.shape[0]}")
    if attach is not None and attach.shape != initial.shape:
        raise ScenarioError(f"[team]: initial has {initial.shape[0]} robots but attach has "
                            f"{attach.shape[0]} points")
    if initial.shape[0] < 3:
        raise ScenarioError(f"[team]: {initial.shape[0]} robots cannot hold the object level "
                            "(it pivots about their line); a team needs at least 3")
    return TeamSpec(initial=initial, target=target, attach=attach)


def _parse_limits(data: dict[str, Any]) -> LimitsSpec:
    lim = table(data, "limits", "scenario")
    check_keys(lim, "[limits]", {"target_tolerance_m", "collision_threshold_m", "max_time_s"},
                {"max_tilt_deg"})
    tilt = number(lim, "max_tilt_deg", "[limits]", LimitsSpec().max_tilt_deg, positive=True)
    if tilt >= 90:
        raise ScenarioError(f"[limits].max_tilt_deg must be below 90, got {tilt:g}")
    return LimitsSpec(
        target_tolerance_m=number(lim, "target_tolerance_m", "[limits]", positive=True),
        collision_threshold_m=number(lim, "collision_threshold_m", "[limits]", nonnegative=True),
        max_time_s=number(lim, "max_time_s", "[limits]", positive=True),
        max_tilt_deg=tilt,
    )


def _parse_object(data: dict[str, Any]) -> ObjectSpec:
    obj_t = table(data, "object", "scenario", required=False)
    check_keys(obj_t, "[object]", set(),
               {"size_m", "mass_kg", "clearance_m", "vertices", "height_m"})
    d = ObjectSpec()
    mass = number(obj_t, "mass_kg", "[object]", d.mass_kg, positive=True)
    clearance = number(obj_t, "clearance_m", "[object]", d.clearance_m, positive=True)
    if "vertices" not in obj_t:
        if "height_m" in obj_t:
            raise ScenarioError("[object].height_m is a prism's (with vertices); a box's "
                                "height is the third number of size_m")
        return ObjectSpec(
            size_m=vector(obj_t, "size_m", "[object]", 3, d.size_m, positive=True),  # type: ignore[arg-type]
            mass_kg=mass, clearance_m=clearance)
    if "size_m" in obj_t:
        raise ScenarioError("[object]: give size_m (a box) or vertices and height_m (a "
                            "prism), not both")
    verts = convex_polygon(points(obj_t, "vertices", "[object]"), "[object].vertices")
    height = number(obj_t, "height_m", "[object]", d.size_m[2], positive=True)
    extent = verts.max(axis=0) - verts.min(axis=0)
    return ObjectSpec(size_m=(float(extent[0]), float(extent[1]), height), mass_kg=mass,
                      clearance_m=clearance,
                      vertices=tuple((float(x), float(y)) for x, y in verts))


def _parse_robot(data: dict[str, Any]) -> RobotSpec:
    rob_t = table(data, "robot", "scenario", required=False)
    check_keys(rob_t, "[robot]", set(),
                {"mass_kg", "radius_m", "max_speed_mps", "kv", "max_force_n"})
    d = RobotSpec()
    return RobotSpec(
        mass_kg=number(rob_t, "mass_kg", "[robot]", d.mass_kg, positive=True),
        radius_m=number(rob_t, "radius_m", "[robot]", d.radius_m, positive=True),
        max_speed_mps=number(rob_t, "max_speed_mps", "[robot]", d.max_speed_mps,
                              positive=True),
        kv=number(rob_t, "kv", "[robot]", d.kv, positive=True),
        max_force_n=number(rob_t, "max_force_n", "[robot]", d.max_force_n, positive=True),
    )


def _parse_simulation(data: dict[str, Any]) -> SimulationSpec:
    sim_t = table(data, "simulation", "scenario", required=False)
    check_keys(sim_t, "[simulation]", set(),
                {"control_dt_s", "timestep_s", "gravity_mps2", "settle_s"})
    d = SimulationSpec()
    sim = SimulationSpec(
        control_dt_s=number(sim_t, "control_dt_s", "[simulation]", d.control_dt_s,
                             positive=True),
        timestep_s=number(sim_t, "timestep_s", "[simulation]", d.timestep_s, positive=True),
        gravity_mps2=number(sim_t, "gravity_mps2", "[simulation]", d.gravity_mps2,
                             nonnegative=True),
        settle_s=number(sim_t, "settle_s", "[simulation]", d.settle_s, nonnegative=True),
    )
    ratio = sim.control_dt_s / sim.timestep_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ScenarioError(f"[simulation]: control_dt_s ({sim.control_dt_s:g}) must be a whole "
                            f"multiple of timestep_s ({sim.timestep_s:g})")
    if round(ratio) > MAX_SUBSTEPS:
        raise ScenarioError(f"[simulation]: {round(ratio)} physics steps per control step "
                            f"(control_dt_s / timestep_s) is more than {MAX_SUBSTEPS:,}")
    if sim.settle_s / sim.timestep_s > MAX_SETTLE_STEPS:
        raise ScenarioError(f"[simulation]: settle_s ({sim.settle_s:g}) is more than "
                            f"{MAX_SETTLE_STEPS:,} physics steps")
    return sim


def _check_episode_length(limits: LimitsSpec, sim: SimulationSpec) -> None:
    if limits.max_time_s / sim.control_dt_s > MAX_CONTROL_STEPS:
        raise ScenarioError(f"[limits]: max_time_s ({limits.max_time_s:g}) is more than "
                            f"{MAX_CONTROL_STEPS:,} control steps of {sim.control_dt_s:g} s "
                            "(an episode's history is kept in memory)")
    if limits.max_time_s < sim.control_dt_s:
        raise ScenarioError(f"[limits]: max_time_s ({limits.max_time_s:g}) is shorter than one "
                            f"control step ([simulation] control_dt_s = {sim.control_dt_s:g})")


def parse_scenario(data: dict[str, Any], base_dir: Path, path: Path | None = None) -> Scenario:
    """Validate a scenario's raw TOML table.

    Geometry that needs the terrain (robots on the map, on traversable cells, on the object's
    vertices) is checked later, by `testbed.sim.world.build_world`.

    Args:
        data: The parsed TOML document.
        base_dir: Directory that relative terrain paths are resolved against.
        path: The scenario file, for messages.

    Returns:
        The scenario.

    Raises:
        ScenarioError: On any unknown key, wrong type or inconsistent value.
    """
    sections = {"terrain", "traversability", "team", "limits"}
    check_keys(data, "scenario", {"name"}, sections | _OPTIONAL_SECTIONS)
    name = folder_name(data)
    terrain, prior, sensing = _parse_maps(data, base_dir)
    traversability = _parse_traversability(data)
    team = _parse_team(data)
    limits = _parse_limits(data)
    if sensing.range_m <= limits.collision_threshold_m:
        raise ScenarioError(f"[sensing].range_m ({sensing.range_m:g}) must exceed [limits]."
                            f"collision_threshold_m ({limits.collision_threshold_m:g}): a robot "
                            "would collide before it senses the obstacle")
    obj, robot, sim = _parse_object(data), _parse_robot(data), _parse_simulation(data)
    _check_episode_length(limits, sim)
    description = string(data, "description", "scenario", default="")
    return Scenario(name=name, terrain=terrain, traversability=traversability, team=team,
                    limits=limits, object=obj, robot=robot, simulation=sim,
                    description=description, path=path, prior=prior, sensing=sensing)


def _read_toml(path: Path) -> dict[str, Any]:
    text = read_text_file(path, ScenarioError, "scenario file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Args:
        path: The scenario file.

    Returns:
        The scenario.

    Raises:
        ScenarioError: If the file is missing, is not TOML, or fails validation.
    """
    path = Path(path)
    data = _read_toml(path)
    try:
        return parse_scenario(data, path.parent, path.resolve())
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None


def _parse_traversability(data: dict[str, Any]) -> TraversabilitySpec:
    tt = table(data, "traversability", "scenario")
    check_keys(tt, "[traversability]", {"patch_half_width", "max_slope_deg"}, set())
    max_slope = number(tt, "max_slope_deg", "[traversability]", positive=True)
    if max_slope >= 90:
        raise ScenarioError(f"[traversability].max_slope_deg must be below 90, got {max_slope:g}")
    return TraversabilitySpec(
        patch_half_width=integer(tt, "patch_half_width", "[traversability]", minimum=1),
        max_slope_deg=max_slope,
    )


def load_map_spec(path: str | Path) -> Scenario | MapSpec:
    """A scenario file as `python -m testbed.map` reads it: the whole scenario when it has a
    [team], else only its name, terrain and traversability (every other section must still
    be one a scenario has).

    Raises:
        ScenarioError: As `load_scenario`.
    """
    path = Path(path)
    data = _read_toml(path)
    if "team" in data:
        return load_scenario(path)
    try:
        check_keys(data, "scenario", {"name", "terrain", "traversability"}, _OPTIONAL_SECTIONS)
        terrain, prior, _ = _parse_maps(data, path.parent)
        return MapSpec(folder_name(data), terrain, _parse_traversability(data), path.resolve(),
                       prior)
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
