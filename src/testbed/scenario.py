"""Scenario files: frozen dataclasses and strict TOML loading."""

from __future__ import annotations

import math
import tomllib
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import ScenarioError, read_text_file

_TERRAIN_SOURCES = ("fbm", "features", "file", "dem")
_FEATURE_SHAPES = ("disc", "rect")


@dataclass(frozen=True)
class Feature:
    """A raised terrain feature (a mesa with smooth flanks) on an artificial map.

    Attributes:
        shape: "disc" or "rect".
        center: (x, y) of the centre in [m], map frame.
        radius_m: Radius of a disc's flat top in [m].
        size_m: (width, height) of a rect's flat top in [m].
        yaw_deg: Rotation of a rect about its centre in [deg].
        height_m: Height of the flat top above the base in [m] (negative digs a pit).
        flank_m: Horizontal width of the smooth (cosine) flank in [m].
    """

    shape: str
    center: tuple[float, float]
    height_m: float
    radius_m: float = 0.0
    size_m: tuple[float, float] = (0.0, 0.0)
    yaw_deg: float = 0.0
    flank_m: float = 1.5


@dataclass(frozen=True)
class FbmSpec:
    """Fractional Brownian surface parameters.

    Attributes:
        seed: RNG seed of the spectral synthesis.
        hurst: Hurst exponent H in (0, 1); larger is smoother.
        relief_m: Peak-to-peak elevation range in [m].
        cutoff_m: Shortest wavelength kept in [m] (0 keeps all down to the grid).
    """

    seed: int
    hurst: float
    relief_m: float
    cutoff_m: float = 0.0


@dataclass(frozen=True)
class TerrainSpec:
    """Where the elevation map comes from.

    Attributes:
        source: "fbm", "features", "file" or "dem".
        size_m: (x, y) extent in [m] for generated maps.
        resolution_m: Grid spacing in [m] for generated maps and .npy files.
        fbm: fBm parameters (source "fbm", or the base of "features").
        features: Raised features (source "features").
        path: Absolute path of the .npy or GeoTIFF file.
        window: (col_off, row_off, width, height) pixel window of a DEM, or None.
        band: Raster band of a DEM (1-based).
    """

    source: str
    size_m: tuple[float, float] = (0.0, 0.0)
    resolution_m: float = 0.0
    fbm: FbmSpec | None = None
    features: tuple[Feature, ...] = ()
    path: Path | None = None
    window: tuple[int, int, int, int] | None = None
    band: int = 1


@dataclass(frozen=True)
class TraversabilitySpec:
    """Terrain traversability analysis parameters.

    Attributes:
        patch_half_width: L: each patch is (2L+1) x (2L+1) cells.
        max_slope_deg: Cells with a slope at or above this are obstacles, in [deg].
    """

    patch_half_width: int = 2
    max_slope_deg: float = 3.0


@dataclass(frozen=True)
class TeamSpec:
    """Robots' start and target positions, one row per robot, in [m]."""

    initial: np.ndarray = field(repr=False)
    target: np.ndarray = field(repr=False)

    @property
    def n_robots(self) -> int:
        """Number of robots in the team."""
        return int(self.initial.shape[0])


@dataclass(frozen=True)
class LimitsSpec:
    """Episode limits.

    Attributes:
        target_tolerance_m: A robot has arrived within this distance of its target, in [m].
        collision_threshold_m: A robot at or under this distance from an obstacle collides, in [m].
        max_time_s: Episode time limit in [s], at least one control step; an episode ends at
            the first control step at or after it.
    """

    target_tolerance_m: float = 0.2
    collision_threshold_m: float = 1.0
    max_time_s: float = 200.0


@dataclass(frozen=True)
class ObjectSpec:
    """The transported box.

    Attributes:
        size_m: (length x, width y, height z) of the box in [m]; robots sit at its plan corners.
        mass_kg: Mass of the box in [kg].
        clearance_m: Height of the box's underside above the robots' contact points in [m].
    """

    size_m: tuple[float, float, float] = (2.0, 2.0, 0.3)
    mass_kg: float = 20.0
    clearance_m: float = 0.5


@dataclass(frozen=True)
class RobotSpec:
    """The robots: point masses touching the terrain.

    Attributes:
        mass_kg: Mass of each robot in [kg].
        radius_m: Radius of each robot's contact sphere in [m].
        max_speed_mps: Commands are capped at this planar speed in [m/s].
        kv: Velocity-actuator gain in [N s/m].
        max_force_n: Force limit of each planar velocity actuator (x and y) in [N]: the
            robots' traction. It bounds the internal forces when commands disagree, which
            would otherwise tip the box over on rough ground.
    """

    mass_kg: float = 10.0
    radius_m: float = 0.1
    max_speed_mps: float = 4.0
    kv: float = 500.0
    max_force_n: float = 2000.0


@dataclass(frozen=True)
class SimulationSpec:
    """Time stepping and environment.

    Attributes:
        control_dt_s: Control period in [s].
        timestep_s: Physics time step in [s]; control_dt_s must be a multiple.
        gravity_mps2: Magnitude of gravity in [m/s^2] (Mars by default).
        settle_s: Time the team rests at the start before the episode clock starts, in [s].
    """

    control_dt_s: float = 0.1
    timestep_s: float = 0.01
    gravity_mps2: float = 3.721
    settle_s: float = 0.5

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.control_dt_s / self.timestep_s))


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario."""

    name: str
    terrain: TerrainSpec
    traversability: TraversabilitySpec
    team: TeamSpec
    limits: LimitsSpec
    object: ObjectSpec
    robot: RobotSpec
    simulation: SimulationSpec
    description: str = ""
    path: Path | None = None


# --- strict parsing helpers -------------------------------------------------------------------


def _check_keys(table: dict[str, Any], where: str, required: set[str], optional: set[str]) -> None:
    unknown = sorted(set(table) - required - optional)
    if unknown:
        valid = ", ".join(sorted(required | optional))
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (valid keys: {valid})")
    missing = sorted(required - set(table))
    if missing:
        raise ScenarioError(f"{where}: missing required key {missing[0]!r}")


def _table(parent: dict[str, Any], key: str, where: str, required: bool = True) -> dict[str, Any]:
    if key not in parent:
        if required:
            raise ScenarioError(f"{where}: missing required section [{key}]")
        return {}
    value = parent[key]
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: [{key}] must be a table, got {type(value).__name__}")
    return value


MAX_SUBSTEPS = 10_000  # physics steps per control step
MAX_SETTLE_STEPS = 1_000_000  # physics steps of the settling phase
MAX_CONTROL_STEPS = 200_000  # control steps of one episode (its history is kept in memory)


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None,
            positive: bool = False, nonnegative: bool = False) -> float:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where}.{key} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{where}.{key} must be finite, got {value}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}.{key} must be positive, got {value:g}")
    if nonnegative and value < 0:
        raise ScenarioError(f"{where}.{key} must not be negative, got {value:g}")
    return value


def _integer(table: dict[str, Any], key: str, where: str, default: int | None = None,
             minimum: int | None = None) -> int:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}.{key} must be an integer, got {type(value).__name__}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{where}.{key} must be at least {minimum}, got {value}")
    return value


def _string(table: dict[str, Any], key: str, where: str, default: str | None = None,
            choices: tuple[str, ...] | None = None) -> str:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if not isinstance(value, str):
        raise ScenarioError(f"{where}.{key} must be a string, got {type(value).__name__}")
    if choices is not None and value not in choices:
        raise ScenarioError(f"{where}.{key} = {value!r} is not one of: {', '.join(choices)}")
    return value


def _file_path(table: dict[str, Any], key: str, where: str, base_dir: Path) -> Path:
    """A file path, relative to the scenario's directory, made absolute."""
    text = _string(table, key, where)
    if not text or "\0" in text:
        raise ScenarioError(f"{where}.{key} must be a file path, got {text!r}")
    try:
        return (base_dir / text).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop raises RuntimeError
        raise ScenarioError(f"{where}.{key}: cannot resolve {text!r} ({exc})") from None


COORDINATE_MAX_M = 1e9  # team positions: far beyond any map (25M cells), and safe to square
NAME_MAX = 100  # characters; a scenario's name also names its output folder


def _name(data: dict[str, Any]) -> str:
    """The scenario's name, which also names its output folder, so it must be a folder name."""
    name = _string(data, "name", "scenario")
    if not name.strip():
        raise ScenarioError("scenario: name must not be empty")
    if (len(name) > NAME_MAX or name in (".", "..") or any(c in "/\\|" for c in name)
            or any(unicodedata.category(c).startswith("C") for c in name)):
        # "|" would also break the report's tables
        raise ScenarioError(f"scenario: name {name[:40]!r} must be usable as a folder name: at "
                            f"most {NAME_MAX} characters, not '.' or '..', and no '/', '\\', "
                            "'|' or control characters")
    return name


def output_names(names: list[str]) -> list[str]:
    """Folder names for several scenarios' outputs: their names, each prefixed with its
    position ("01-", "02-", ...) if two names are the same."""
    if len(set(names)) == len(names):
        return list(names)
    return [f"{i + 1:02d}-{n}" for i, n in enumerate(names)]


def _vector(table: dict[str, Any], key: str, where: str, length: int,
            default: tuple[float, ...] | None = None, positive: bool = False) -> tuple[float, ...]:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if isinstance(value, int | float) and not isinstance(value, bool) and length == 2:
        value = [value, value]  # a scalar size means a square
    if (not isinstance(value, list) or len(value) != length
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)):
        raise ScenarioError(f"{where}.{key} must be a list of {length} numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise ScenarioError(f"{where}.{key} must be finite")
    if positive and any(v <= 0 for v in out):
        raise ScenarioError(f"{where}.{key} must be positive, got {list(out)}")
    return out


def _points(table: dict[str, Any], key: str, where: str) -> np.ndarray:
    if key not in table:
        raise ScenarioError(f"{where}: missing required key {key!r}")
    value = table[key]
    ok = isinstance(value, list) and len(value) > 0 and all(
        isinstance(row, list) and len(row) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
        for row in value
    )
    if not ok:
        raise ScenarioError(f"{where}.{key} must be a non-empty list of [x, y] pairs of numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError:  # an integer too large for a float
        arr = np.array([np.inf])
    if not np.all(np.isfinite(arr)) or np.abs(arr).max() > COORDINATE_MAX_M:
        raise ScenarioError(f"{where}.{key} must be finite and within +-{COORDINATE_MAX_M:g} m")
    return arr


# --- sections ---------------------------------------------------------------------------------

_OPTIONAL_SECTIONS = {"description", "object", "robot", "simulation", "team", "limits"}


def _parse_fbm(table: dict[str, Any], where: str) -> FbmSpec:
    hurst = _number(table, "hurst", where)
    if not 0.0 < hurst < 1.0:
        raise ScenarioError(f"{where}.hurst must be in (0, 1), got {hurst:g}")
    return FbmSpec(
        seed=_integer(table, "seed", where, minimum=0),
        hurst=hurst,
        relief_m=_number(table, "relief_m", where, nonnegative=True),
        cutoff_m=_number(table, "cutoff_m", where, default=0.0, nonnegative=True),
    )


def _parse_feature(table: Any, where: str) -> Feature:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    shape = _string(table, "shape", where, choices=_FEATURE_SHAPES)
    if shape == "disc":
        _check_keys(table, where, {"shape", "center", "radius", "height_m"}, {"flank_m"})
        radius = _number(table, "radius", where, positive=True)
        size: tuple[float, float] = (0.0, 0.0)
        yaw = 0.0
    else:
        _check_keys(table, where, {"shape", "center", "size", "height_m"}, {"flank_m", "yaw_deg"})
        radius = 0.0
        size = _vector(table, "size", where, 2, positive=True)  # type: ignore[assignment]
        yaw = _number(table, "yaw_deg", where, default=0.0)
    return Feature(
        shape=shape,
        center=_vector(table, "center", where, 2),  # type: ignore[arg-type]
        height_m=_number(table, "height_m", where),
        radius_m=radius,
        size_m=size,
        yaw_deg=yaw,
        flank_m=_number(table, "flank_m", where, default=1.5, positive=True),
    )


def _parse_terrain(table: dict[str, Any], base_dir: Path) -> TerrainSpec:
    where = "[terrain]"
    source = _string(table, "source", where, choices=_TERRAIN_SOURCES)
    if source == "fbm":
        _check_keys(table, where, {"source", "size_m", "resolution_m", "seed", "hurst",
                                   "relief_m"}, {"cutoff_m"})
        return TerrainSpec(
            source=source,
            size_m=_vector(table, "size_m", where, 2, positive=True),  # type: ignore[arg-type]
            resolution_m=_number(table, "resolution_m", where, positive=True),
            fbm=_parse_fbm(table, where),
        )
    if source == "features":
        _check_keys(table, where, {"source", "size_m", "resolution_m"}, {"base", "features"})
        base = table.get("base", "flat")
        fbm = None
        if isinstance(base, dict):
            _check_keys(base, f"{where}.base", {"kind"}, {"seed", "hurst", "relief_m", "cutoff_m"})
            kind = _string(base, "kind", f"{where}.base", choices=("flat", "fbm"))
            if kind == "fbm":
                fbm = _parse_fbm(base, f"{where}.base")
        elif base != "flat":
            raise ScenarioError(f"{where}.base must be \"flat\" or a table with kind = \"fbm\"")
        raw = table.get("features", [])
        if not isinstance(raw, list):
            raise ScenarioError(f"{where}.features must be an array of tables [[terrain.features]]")
        features = tuple(_parse_feature(f, f"[[terrain.features]] #{i + 1}")
                         for i, f in enumerate(raw))
        return TerrainSpec(
            source=source,
            size_m=_vector(table, "size_m", where, 2, positive=True),  # type: ignore[arg-type]
            resolution_m=_number(table, "resolution_m", where, positive=True),
            fbm=fbm,
            features=features,
        )
    if source == "file":
        _check_keys(table, where, {"source", "path", "resolution_m"}, set())
        return TerrainSpec(
            source=source,
            resolution_m=_number(table, "resolution_m", where, positive=True),
            path=_file_path(table, "path", where, base_dir),
        )
    _check_keys(table, where, {"source", "path"}, {"window", "band"})
    window = None
    if "window" in table:
        w = table["window"]
        if (not isinstance(w, list) or len(w) != 4
                or any(isinstance(v, bool) or not isinstance(v, int) for v in w)):
            raise ScenarioError(f"{where}.window must be integers [col_off, row_off, width, "
                                "height]")
        if w[0] < 0 or w[1] < 0 or w[2] <= 0 or w[3] <= 0:
            raise ScenarioError(f"{where}.window needs offsets >= 0 and a positive width and "
                                "height")
        window = (w[0], w[1], w[2], w[3])
    return TerrainSpec(
        source=source,
        path=_file_path(table, "path", where, base_dir),
        window=window,
        band=_integer(table, "band", where, default=1, minimum=1),
    )


def parse_scenario(data: dict[str, Any], base_dir: Path, path: Path | None = None) -> Scenario:
    """Validate a scenario's raw TOML table.

    Geometry that needs the terrain (robots on the map, on traversable cells, on the object's
    vertices) is checked later, by `testbed.world.build_layout` and `testbed.world.check_scenario`.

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
    _check_keys(data, "scenario", {"name"}, sections | _OPTIONAL_SECTIONS)
    name = _name(data)

    terrain = _parse_terrain(_table(data, "terrain", "scenario"), base_dir)
    traversability = _parse_traversability(data)

    team_t = _table(data, "team", "scenario")
    _check_keys(team_t, "[team]", {"initial", "target"}, set())
    initial = _points(team_t, "initial", "[team]")
    target = _points(team_t, "target", "[team]")
    if initial.shape != target.shape:
        raise ScenarioError(f"[team]: initial has {initial.shape[0]} robots but target has "
                            f"{target.shape[0]}")
    if initial.shape[0] < 3:
        raise ScenarioError(f"[team]: {initial.shape[0]} robots cannot hold the object level "
                            "(it pivots about their line); a team needs at least 3")

    lim = _table(data, "limits", "scenario")
    _check_keys(lim, "[limits]", {"target_tolerance_m", "collision_threshold_m", "max_time_s"},
                set())
    limits = LimitsSpec(
        target_tolerance_m=_number(lim, "target_tolerance_m", "[limits]", positive=True),
        collision_threshold_m=_number(lim, "collision_threshold_m", "[limits]", nonnegative=True),
        max_time_s=_number(lim, "max_time_s", "[limits]", positive=True),
    )

    obj_t = _table(data, "object", "scenario", required=False)
    _check_keys(obj_t, "[object]", set(), {"size_m", "mass_kg", "clearance_m"})
    d_obj = ObjectSpec()
    obj = ObjectSpec(
        size_m=_vector(obj_t, "size_m", "[object]", 3, d_obj.size_m, positive=True),  # type: ignore[arg-type]
        mass_kg=_number(obj_t, "mass_kg", "[object]", d_obj.mass_kg, positive=True),
        clearance_m=_number(obj_t, "clearance_m", "[object]", d_obj.clearance_m, positive=True),
    )

    rob_t = _table(data, "robot", "scenario", required=False)
    _check_keys(rob_t, "[robot]", set(),
                {"mass_kg", "radius_m", "max_speed_mps", "kv", "max_force_n"})
    d_rob = RobotSpec()
    robot = RobotSpec(
        mass_kg=_number(rob_t, "mass_kg", "[robot]", d_rob.mass_kg, positive=True),
        radius_m=_number(rob_t, "radius_m", "[robot]", d_rob.radius_m, positive=True),
        max_speed_mps=_number(rob_t, "max_speed_mps", "[robot]", d_rob.max_speed_mps,
                              positive=True),
        kv=_number(rob_t, "kv", "[robot]", d_rob.kv, positive=True),
        max_force_n=_number(rob_t, "max_force_n", "[robot]", d_rob.max_force_n, positive=True),
    )

    sim_t = _table(data, "simulation", "scenario", required=False)
    _check_keys(sim_t, "[simulation]", set(),
                {"control_dt_s", "timestep_s", "gravity_mps2", "settle_s"})
    d_sim = SimulationSpec()
    sim = SimulationSpec(
        control_dt_s=_number(sim_t, "control_dt_s", "[simulation]", d_sim.control_dt_s,
                             positive=True),
        timestep_s=_number(sim_t, "timestep_s", "[simulation]", d_sim.timestep_s, positive=True),
        gravity_mps2=_number(sim_t, "gravity_mps2", "[simulation]", d_sim.gravity_mps2,
                             nonnegative=True),
        settle_s=_number(sim_t, "settle_s", "[simulation]", d_sim.settle_s, nonnegative=True),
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
    if limits.max_time_s / sim.control_dt_s > MAX_CONTROL_STEPS:
        raise ScenarioError(f"[limits]: max_time_s ({limits.max_time_s:g}) is more than "
                            f"{MAX_CONTROL_STEPS:,} control steps of {sim.control_dt_s:g} s "
                            "(an episode's history is kept in memory)")
    if limits.max_time_s < sim.control_dt_s:
        raise ScenarioError(f"[limits]: max_time_s ({limits.max_time_s:g}) is shorter than one "
                            f"control step ([simulation] control_dt_s = {sim.control_dt_s:g})")

    description = _string(data, "description", "scenario", default="")
    return Scenario(name=name, terrain=terrain, traversability=traversability,
                    team=TeamSpec(initial=initial, target=target), limits=limits, object=obj,
                    robot=robot, simulation=sim, description=description, path=path)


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


@dataclass(frozen=True)
class MapSpec:
    """What terrain analysis needs of a scenario file: its name, terrain and traversability.

    A file for `python -m testbed.map` may leave out [team] and [limits] (a map being
    prepared, before its start and target cells are chosen).
    """

    name: str
    terrain: TerrainSpec
    traversability: TraversabilitySpec
    path: Path | None = None


def _parse_traversability(data: dict[str, Any]) -> TraversabilitySpec:
    tt = _table(data, "traversability", "scenario")
    _check_keys(tt, "[traversability]", {"patch_half_width", "max_slope_deg"}, set())
    max_slope = _number(tt, "max_slope_deg", "[traversability]", positive=True)
    if max_slope >= 90:
        raise ScenarioError(f"[traversability].max_slope_deg must be below 90, got {max_slope:g}")
    return TraversabilitySpec(
        patch_half_width=_integer(tt, "patch_half_width", "[traversability]", minimum=1),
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
        _check_keys(data, "scenario", {"name", "terrain", "traversability"}, _OPTIONAL_SECTIONS)
        terrain = _parse_terrain(_table(data, "terrain", "scenario"), path.parent)
        return MapSpec(_name(data), terrain, _parse_traversability(data), path.resolve())
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
