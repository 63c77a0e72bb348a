"""Scenario dataclasses: terrain, rocks, prior map, sensing, team, limits, object, robot."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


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
class RockFieldSpec:
    """A field of rocks added to the ground truth (Golombek & Rapp 1997, JGR 102(E2)).

    The cumulative fractional area covered by rocks of diameter >= D is
    F_k(D) = k exp(-q(k) D), q(k) = 1.79 + 0.152 / k (`testbed.terrain.rocks`).

    Attributes:
        abundance: k, the total fractional area covered by rocks, in [0, 1] (0.02 at Phoenix,
            0.05 at Spirit, 0.19 at Pathfinder; 0 draws none).
        seed: Seed of the draw.
        diameter_m: (min, max) diameter of the rocks drawn, in [m].
        height_ratio: A rock's height over its diameter (about 0.5: Golombek et al. 2003,
            2008).
        detect_m: Rocks of at least this diameter, in [m], are resolved from orbit and so are
            on the prior map too; smaller ones are on the ground only.
    """

    abundance: float
    seed: int
    diameter_m: tuple[float, float] = (0.5, 3.0)
    height_ratio: float = 0.5
    detect_m: float = 1.5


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
        rocks: A rock field on top of the elevation (the ground truth's only), or None.
    """

    source: str
    size_m: tuple[float, float] = (0.0, 0.0)
    resolution_m: float = 0.0
    fbm: FbmSpec | None = None
    features: tuple[Feature, ...] = ()
    path: Path | None = None
    window: tuple[int, int, int, int] | None = None
    band: int = 1
    rocks: RockFieldSpec | None = None


@dataclass(frozen=True)
class SensingSpec:
    """What each robot senses of the true terrain.

    Attributes:
        range_m: A robot senses the obstacle region only within this distance of itself,
            in [m]; beyond it, it sees no obstacle (inf: unlimited).
    """

    range_m: float = math.inf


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
    """Robots' start and target positions, one row per robot, in [m].

    Attributes:
        initial: (N, 2) start positions in the map frame.
        target: (N, 2) target positions in the map frame.
        attach: (N, 2) where each robot holds the object, in the object's frame (its centre,
            x along its length), anywhere on its footprint; None: the robots are on the box's
            vertices, matched to them (`testbed.sim.layout.build_layout`).
    """

    initial: np.ndarray = field(repr=False)
    target: np.ndarray = field(repr=False)
    attach: np.ndarray | None = field(default=None, repr=False)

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
        max_tilt_deg: The box's |roll| and |pitch| must stay below this, in [deg] (the
            paper's 3 deg, the same number as its slope threshold but another limit).
    """

    target_tolerance_m: float = 0.2
    collision_threshold_m: float = 1.0
    max_time_s: float = 200.0
    max_tilt_deg: float = 3.0


@dataclass(frozen=True)
class ObjectSpec:
    """The transported object: a box, or a prism on a convex polygon.

    Attributes:
        size_m: (length x, width y, height z) of the box in [m]; robots sit at its plan corners.
            For a prism: its footprint's extent along x and y, and its height.
        mass_kg: Mass of the object in [kg].
        clearance_m: Height of the object's underside above the robots' contact points in [m].
        vertices: A prism's footprint, its convex polygon's vertices counter-clockwise in the
            object's frame in [m] (empty: the box of ``size_m``, centred on the frame).
    """

    size_m: tuple[float, float, float] = (2.0, 2.0, 0.3)
    mass_kg: float = 20.0
    clearance_m: float = 0.5
    vertices: tuple[tuple[float, float], ...] = ()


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
    """A complete, validated scenario.

    ``terrain`` is the ground truth (simulated, sensed, collided with); ``prior`` is the map
    that plans are made on, when it is another (None: the truth before its rocks, with the
    rocks resolved from orbit, `RockFieldSpec.detect_m`).
    """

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
    prior: TerrainSpec | None = None
    sensing: SensingSpec = field(default_factory=SensingSpec)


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
    prior: TerrainSpec | None = None


@dataclass(frozen=True)
class GeneratorSpec:
    """How random scenarios are drawn (`testbed.scenario.generate`). The defaults are the
    paper test map's terrain statistics.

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
        turns_deg: If given, the target yaw is the start yaw turned by one of these, drawn
            uniformly (else it is drawn on its own, in [0, 90) deg).
        object_size_m: The box the team carries, (x, y, z) in [m] (a prism's extent and
            height).
        attach: Where each robot holds it, in its frame, in [m] (empty: its four vertices).
        object_vertices: A prism's footprint instead of the box (`ObjectSpec.vertices`).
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
    turns_deg: tuple[float, ...] = ()
    object_size_m: tuple[float, float, float] = (2.0, 2.0, 0.3)
    attach: tuple[tuple[float, float], ...] = ()
    object_vertices: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "turns_deg", tuple(float(v) for v in self.turns_deg))
        object.__setattr__(self, "object_vertices",
                           tuple((float(x), float(y)) for x, y in self.object_vertices))
        object.__setattr__(self, "object_size_m", tuple(float(v) for v in self.object_size_m))
        object.__setattr__(self, "attach", tuple((float(x), float(y)) for x, y in self.attach))
        if not all(math.isfinite(v) for v in self.turns_deg):
            raise ValueError(f"turns_deg must be finite, got {self.turns_deg}")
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
