"""The transport world: terrain, traversability, layout, and the MuJoCo scene built from models/."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
from scipy import ndimage

from testbed._repo import SCENE_XML, models_dir
from testbed.errors import ScenarioError, TerrainError
from testbed.scenario.load import load_scenario
from testbed.scenario.spec import MapSpec, Scenario
from testbed.sim.layout import Layout, build_layout
from testbed.terrain.clearance import ClearanceField
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.nearest import NearestObstacle
from testbed.terrain.rocks import KeepClear, Rocks
from testbed.terrain.sources import build_maps
from testbed.terrain.traversability import TraversabilityMap, analyze

_ROBOT_XML = "robot.xml"
HFIELD_BASE_M = 1.0  # thickness of the heightfield slab below its lowest point [m]
_SPAWN_GAP_M = 0.005  # the robots start this far above the highest terrain under them [m]


def check_placement(scenario: Scenario, elevation: ElevationMap, tmap: TraversabilityMap
                    ) -> None:
    """Check that every start and target is on the map and on a traversable cell.

    Raises:
        ScenarioError: Naming the first robot and position that fails.
    """
    for label, pts in (("initial", scenario.team.initial), ("target", scenario.team.target)):
        inside = elevation.contains(pts)
        xmax, ymax = elevation.extent
        for i in np.nonzero(~inside)[0]:
            raise ScenarioError(f"[team].{label}: robot {i + 1} at {pts[i].tolist()} is outside "
                                f"the map (0..{xmax:g} x 0..{ymax:g} m)")
        cols = np.rint(pts[:, 0] / elevation.dx).astype(int)
        rows = np.rint(pts[:, 1] / elevation.dy).astype(int)
        ok = tmap.traversable[rows, cols]
        for i in np.nonzero(~ok)[0]:
            slope = tmap.slope_deg[rows[i], cols[i]]
            why = "NoData" if not np.isfinite(slope) else f"slope {slope:.2f} deg"
            raise ScenarioError(f"[team].{label}: robot {i + 1} at {pts[i].tolist()} is on a "
                                f"non-traversable cell ({why})")


def filled_elevation(elevation: ElevationMap) -> np.ndarray:
    """The elevation with NoData replaced by the nearest valid value (for the heightfield)."""
    z = elevation.elevation
    valid = elevation.valid
    if valid.all():
        return z
    _, (rows, cols) = ndimage.distance_transform_edt(~valid, return_indices=True)
    return z[rows, cols]


@dataclass(frozen=True)
class WorldIds:
    """Ids of the named MuJoCo elements the simulation uses."""

    box_body: int
    box_qpos: int
    box_qvel: int
    robot_bodies: tuple[int, ...]
    robot_sites: tuple[int, ...]
    actuators: np.ndarray  # (N, 2): x and y actuator of each robot


class World:
    """A scenario's terrain, traversability map, layout and compiled MuJoCo model.

    Build one with `build_world`. The MjModel is compiled lazily, so kinematic-only users do
    not pay for it.

    ``elevation`` and ``tmap`` are the ground truth: simulated, sensed and collided with.
    ``prior_elevation`` and ``prior_tmap`` are the map plans are made on (on the truth's
    grid); they are the very same objects as the truth's where the scenario has neither a
    [prior] nor rocks. ``rocks`` are the rocks on the truth (None without [terrain.rocks]),
    ``unmapped_rocks`` those of them missing from the prior.
    """

    def __init__(self, scenario: Scenario, elevation: ElevationMap, tmap: TraversabilityMap,
                 layout: Layout, prior_elevation: ElevationMap | None = None,
                 prior_tmap: TraversabilityMap | None = None, rocks: Rocks | None = None,
                 unmapped_rocks: Rocks | None = None) -> None:
        self.scenario = scenario
        self.elevation = elevation
        self.tmap = tmap
        self.layout = layout
        self.nearest = NearestObstacle(tmap)
        self.prior_elevation = elevation if prior_elevation is None else prior_elevation
        self.prior_tmap = tmap if prior_tmap is None else prior_tmap
        self.rocks = rocks
        self.unmapped_rocks = unmapped_rocks

    @property
    def sensing_range_m(self) -> float:
        """A robot senses the true obstacle region within this distance, in [m] (inf: all)."""
        return self.scenario.sensing.range_m

    @cached_property
    def prior_ground(self) -> ElevationMap:
        """The prior map with NoData filled from the nearest valid cell (`ground`'s twin, for
        planners that read the surface, e.g. its tilt)."""
        if self.prior_elevation is self.elevation:
            return self.ground
        e = self.prior_elevation
        return ElevationMap(filled_elevation(e), e.dx, e.dy, source=e.source)

    @cached_property
    def ground(self) -> ElevationMap:
        """The elevation with NoData filled from the nearest valid cell: the surface the
        robots drive on (the MuJoCo heightfield, the kinematic backend's terrain)."""
        e = self.elevation
        return ElevationMap(filled_elevation(e), e.dx, e.dy, source=e.source)

    @property
    def n_robots(self) -> int:
        """Team size."""
        return self.scenario.team.n_robots

    @property
    def leg_m(self) -> float:
        """Height of the box centre above each robot's contact-sphere centre, in [m]."""
        return self.scenario.object.size_m[2] / 2 + self.scenario.object.clearance_m

    @property
    def com_offset_m(self) -> float:
        """Height of the team's centre of mass relative to the box centre, in [m] (negative)."""
        obj, rob = self.scenario.object, self.scenario.robot
        total = obj.mass_kg + self.n_robots * rob.mass_kg
        return -self.n_robots * rob.mass_kg * self.leg_m / total

    def start_positions(self) -> np.ndarray:
        """(N, 2) robot start positions on the vertices, in [m]."""
        return self.layout.start.apply(self.layout.offsets)

    def goal_positions(self) -> np.ndarray:
        """(N, 2) robot targets on the vertices, in [m]."""
        return self.layout.goal.apply(self.layout.offsets)

    def spawn_qpos(self) -> np.ndarray:
        """The box's free-joint qpos at the start: level, at the start yaw, just above ground."""
        start = self.layout.start
        ground = self.elevation.height_at(self.start_positions())
        ground = np.where(np.isfinite(ground), ground, np.nanmax(self.elevation.elevation))
        z = float(np.max(ground)) + self.scenario.robot.radius_m + self.leg_m + _SPAWN_GAP_M
        half = start.yaw / 2
        return np.array([start.x, start.y, z, math.cos(half), 0.0, 0.0, math.sin(half)])

    @cached_property
    def spec(self) -> mujoco.MjSpec:
        """The scene as an MjSpec, edited from models/ by element name."""
        return self.make_spec()

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model.

        Raises:
            ScenarioError: If MuJoCo refuses the scene (sizes or masses it cannot simulate).
        """
        try:
            return self.spec.compile()
        except ValueError as exc:
            where = self.scenario.path.name if self.scenario.path else self.scenario.name
            reason = " ".join(str(exc).split())
            raise ScenarioError(f"{where}: MuJoCo cannot build this scenario's model "
                                f"({reason})") from None

    @cached_property
    def ids(self) -> WorldIds:
        """Ids of the named elements in `model`."""
        m = self.model
        box = m.body("box")
        joint = m.joint("box_joint")
        n = self.n_robots
        acts = np.array([[m.actuator(f"robot{i}_v{ax}").id for ax in "xy"] for i in range(n)])
        return WorldIds(
            box_body=box.id,
            box_qpos=int(joint.qposadr[0]),
            box_qvel=int(joint.dofadr[0]),
            robot_bodies=tuple(m.body(f"robot{i}_base").id for i in range(n)),
            robot_sites=tuple(m.site(f"robot{i}_actuation").id for i in range(n)),
            actuators=acts,
        )

    def _hfield_layout(self) -> tuple[np.ndarray, float, float]:
        z = self.ground.elevation
        zmin = float(z.min())
        zrange = float(z.max()) - zmin
        norm = (z - zmin) / zrange if zrange > 0 else np.zeros_like(z)
        return norm, zmin, max(zrange, 1e-6)

    def make_spec(self) -> mujoco.MjSpec:
        """A new MjSpec of the scene (to edit, e.g. for rendering; `spec` is the world's own)."""
        sc = self.scenario
        mdir = models_dir()
        spec = mujoco.MjSpec.from_file(str(mdir / SCENE_XML))
        spec.modelname = f"transport_{sc.name}"
        spec.option.timestep = sc.simulation.timestep_s
        spec.option.gravity = [0.0, 0.0, -sc.simulation.gravity_mps2]

        ny, nx = self.elevation.shape
        xmax, ymax = self.elevation.extent
        norm, zmin, zrange = self._hfield_layout()
        hf = spec.hfield("terrain")
        hf.nrow, hf.ncol = ny, nx
        hf.size = [xmax / 2, ymax / 2, zrange, HFIELD_BASE_M]
        # userdata is hfield_data: row r (y = r * dy) after row r - 1, from the bottom up
        hf.userdata = norm.ravel().astype(np.float32).tolist()
        terrain = spec.geom("terrain")
        terrain.pos = [xmax / 2, ymax / 2, zmin]
        spec.texture("terrain_tex").width = 512
        spec.material("terrain_mat").texrepeat = [max(1.0, xmax / 10), max(1.0, ymax / 10)]
        top = spec.camera("top")
        top.pos = [xmax / 2, ymax / 2, zmin + zrange + 1.2 * max(xmax, ymax)]

        box = spec.body("box")
        geom = spec.geom("box_geom")
        geom.size = [sc.object.size_m[0] / 2, sc.object.size_m[1] / 2, sc.object.size_m[2] / 2]
        geom.mass = sc.object.mass_kg
        if sc.object.vertices:  # a prism: its footprint at the bottom and the top
            half = sc.object.size_m[2] / 2
            foot = np.array(sc.object.vertices)
            mesh = spec.add_mesh(name="object_mesh")
            mesh.uservert = np.concatenate([np.c_[foot, np.full(len(foot), z)]
                                            for z in (-half, half)]).ravel().tolist()
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = "object_mesh"

        for i, (ox, oy) in enumerate(self.layout.offsets):
            frame = box.add_frame(pos=[ox, oy, -self.leg_m])
            frame.attach_body(self._robot_spec(mdir).body("base"), f"robot{i}_", "")
        for i in range(self.n_robots):
            for ax, gear in (("x", [1, 0, 0, 0, 0, 0]), ("y", [0, 1, 0, 0, 0, 0])):
                act = spec.add_actuator(name=f"robot{i}_v{ax}")
                act.trntype = mujoco.mjtTrn.mjTRN_SITE
                act.target = f"robot{i}_actuation"
                act.refsite = "world_frame"
                act.gear = gear
                act.set_to_velocity(kv=sc.robot.kv)
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-sc.robot.max_force_n, sc.robot.max_force_n]
        for i, (tx, ty) in enumerate(self.goal_positions()):
            gz = self.elevation.height_at(np.array([tx, ty]))
            gz = float(gz) if np.isfinite(gz) else zmin
            spec.worldbody.add_site(name=f"target{i}", pos=[tx, ty, gz + 0.05],
                                    size=[sc.limits.target_tolerance_m, 0.02, 0],
                                    type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    rgba=[0.1, 0.9, 0.2, 0.6], group=1)
        key = spec.add_key(name="home")
        key.qpos = self.spawn_qpos().tolist()
        return spec

    def _robot_spec(self, mdir: Path) -> mujoco.MjSpec:
        """models/robot.xml with this scenario's robot mass, size and strut length."""
        sc = self.scenario
        robot = mujoco.MjSpec.from_file(str(mdir / _ROBOT_XML))
        foot = robot.geom("foot")
        foot.size = [sc.robot.radius_m, 0, 0]
        foot.mass = sc.robot.mass_kg
        robot.geom("strut").fromto = [0, 0, 0, 0, 0, sc.object.clearance_m]
        robot.site("actuation").pos = [0, 0, self.leg_m + self.com_offset_m]
        return robot

    def to_xml(self, out_dir: Path) -> Path:
        """Write the scene as a self-contained MJCF file ``scene.xml`` (the heightfield's
        elevation data inline), which ``python -m mujoco.viewer --mjcf=scene.xml`` opens with
        the team at its start pose.

        The file's box body holds the start pose (and so does its keyframe "home"). The
        simulated model keeps the box at the origin and starts from the keyframe: a body pose
        would change quantities MuJoCo computes at qpos0 (such as the solver's inverse
        weights) in their last bits, and so every episode that does not start axis-aligned.
        """
        out_dir.mkdir(parents=True, exist_ok=True)
        spec = self.make_spec()
        spawn = self.spawn_qpos()
        box = spec.body("box")
        box.pos, box.quat = spawn[:3].tolist(), spawn[3:].tolist()
        path = out_dir / "scene.xml"
        path.write_text(spec.to_xml(), encoding="utf-8")
        return path


def analysed_terrain(spec: Scenario | MapSpec) -> tuple[ElevationMap, TraversabilityMap]:
    """A scenario's (or a map file's) elevation map and its traversability analysis.

    Raises:
        TerrainError: For a bad terrain source, named by the scenario file.
    """
    try:
        elevation = build_maps(spec.terrain, spec.prior).truth
        tmap = analyze(elevation, spec.traversability.patch_half_width,
                       spec.traversability.max_slope_deg)
    except TerrainError as exc:
        if spec.path is None:
            raise
        raise TerrainError(f"{spec.path.name}: {exc}") from None
    return elevation, tmap


def build_world(scenario: Scenario) -> World:
    """Terrain -> traversability -> layout -> world, with every scenario check.

    Raises:
        ScenarioError: For robots off the object's vertices, off the map or on obstacles.
        TerrainError: For a bad terrain source.
        Either message starts with the scenario file's name, when it has one.
    """
    try:
        layout = build_layout(scenario)
        tr, team = scenario.traversability, scenario.team
        maps = build_maps(scenario.terrain, scenario.prior, KeepClear(
            np.concatenate([team.initial, team.target]), scenario.limits.collision_threshold_m,
            tr.patch_half_width))
        elevation = maps.truth
        tmap = analyze(elevation, tr.patch_half_width, tr.max_slope_deg)
        check_placement(scenario, elevation, tmap)
        prior_tmap = tmap
        if maps.prior is not elevation:
            prior_tmap = analyze(maps.prior, tr.patch_half_width, tr.max_slope_deg)
            try:
                check_placement(scenario, maps.prior, prior_tmap)
            except ScenarioError as exc:
                raise ScenarioError(f"on the prior map: {exc}") from None
        world = World(scenario, elevation, tmap, layout, maps.prior, prior_tmap, maps.rocks,
                      maps.unmapped_rocks)
        check_clearance(world)
    except (ScenarioError, TerrainError) as exc:
        if scenario.path is None:
            raise
        raise type(exc)(f"{scenario.path.name}: {exc}") from None
    return world


def load_world(path: str | Path) -> World:
    """The world of a scenario file (`load_scenario`, then `build_world`)."""
    return build_world(load_scenario(path))


def check_clearance(world: World) -> None:
    """Check that every start and target is farther than the collision threshold from the
    obstacle region, measured as the collision rule does: to the nearest point of an obstacle
    cell or of the map's edge (an episode would otherwise end in a collision at once, or never
    succeed).

    Raises:
        ScenarioError: Naming the first robot and position that fails.
    """
    sc = world.scenario
    thr = sc.limits.collision_threshold_m
    field = ClearanceField([world.tmap])  # one KD-tree for both sets of positions
    for label, pts in (("initial", sc.team.initial), ("target", sc.team.target)):
        _, dist, cells = field.sense(np.asarray(pts, float)[None])
        for i in np.nonzero(dist[0] <= thr)[0]:
            what = "an obstacle" if cells[0, i] <= dist[0, i] else "the map's edge"
            raise ScenarioError(f"[team].{label}: robot {i + 1} at {pts[i].tolist()} is "
                                f"{dist[0, i]:.2f} m from {what}, within the collision "
                                f"threshold ({thr:g} m)")
