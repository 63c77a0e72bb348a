"""What a team knows of the ground: its prior map, updated by what its robots sense and share.

Each robot senses the true traversability and heights of the cells within its sensing range
(`testbed.sim.world.World.sensing_range_m`: an onboard scan analysed as the map was; the
heights show the rocks too small for the analysis to call obstacles, which still tilt the
object when a robot drives over one) and
broadcasts what it sensed, with its own position, to the team over a modelled `Link`. A
message sent at control step k reaches every robot at step k + ``delay_steps``; a lost one is
sent again at the next step (the broadcast medium acknowledges), so it arrives later, but at
every robot at once. Each robot applies the messages as they arrive, its own included (a robot
holds its own scan back until its message is delivered), so every robot's copy of the map and
of the team's positions is the same at every step: the same deterministic planner on the same
shared evidence then gives every robot the same plan. The copies being equal, one object
holds them for a team.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import TraversabilityMap

BUMP_M = 0.02  # a sensed height this far from the prior's changes the shared surface [m]


@dataclass(frozen=True)
class Link:
    """The modelled broadcast between a team's robots (recorded in ``metrics.json``).

    Attributes:
        delay_steps: A message arrives this many control steps after it was sent (>= 1).
        loss: The chance that one sending of a message is lost, in [0, 1); a lost message is
            sent again the next step.
        range_m: The broadcast's range in [m]: every robot of a rigid team is within it (the
            object's largest span), so nothing is out of range; recorded for the reader.
        seed: The seed of the losses (with the scenario's name).
    """

    delay_steps: int = 1
    loss: float = 0.0
    range_m: float = math.inf
    seed: int = 0

    def __post_init__(self) -> None:
        if not float(self.delay_steps).is_integer() or self.delay_steps < 1:
            raise ValueError(f"link 'delay_steps' must be an integer >= 1, got "
                             f"{self.delay_steps!r}")
        if not 0.0 <= float(self.loss) < 1.0:
            raise ValueError(f"link 'loss' must be in [0, 1), got {self.loss!r}")

    def to_dict(self) -> dict[str, float]:
        """As ``metrics.json`` records it."""
        return {"delay_steps": int(self.delay_steps), "loss": float(self.loss),
                "range_m": float(self.range_m), "seed": int(self.seed)}


def disc_cells(radius_m: float, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """Row and column offsets of the cells whose centres lie within a radius of a cell's."""
    rr, rc = int(math.ceil(radius_m / dy)), int(math.ceil(radius_m / dx))
    r, c = np.mgrid[-rr:rr + 1, -rc:rc + 1]
    keep = np.hypot(r * dy, c * dx) <= radius_m
    return r[keep], c[keep]


class TeamKnowledge:
    """One team's shared copy of the map and of its robots' positions (see the module
    docstring).

    Args:
        prior: The map the team starts from (`World.prior_tmap`).
        truth: The ground (`World.tmap`): read only where a robot senses it.
        range_m: The sensing range in [m] (inf: a robot senses the whole map).
        link: The broadcast.
        name: The scenario's name (it seeds the losses with the link's seed).
    """

    def __init__(self, prior: TraversabilityMap, truth: TraversabilityMap, range_m: float,
                 link: Link, name: str, prior_ground: ElevationMap | None = None,
                 truth_ground: ElevationMap | None = None, hazard_m: float | None = None
                 ) -> None:
        if prior.traversable.shape != truth.traversable.shape:
            raise ValueError("the prior and the truth must share a grid")
        self.prior, self.truth, self.link = prior, truth, link
        # the shared surface: the prior's heights, the truth's where sensed (None: not kept)
        self.elevation = None if prior_ground is None else prior_ground.elevation.copy()
        self._true_z = None if truth_ground is None else truth_ground.elevation
        self.bumps = np.zeros(0, dtype=np.intp)  # cells whose heights the last step changed
        self.range_m = float(range_m)
        self.traversable = prior.traversable.copy()  # the shared map
        self.known = np.zeros(prior.traversable.shape, dtype=bool)  # cells sensed and shared
        self.positions: np.ndarray | None = None  # (N, 2) the latest delivered positions
        self.positions_step = -1
        self.messages = 0  # messages delivered (robots x steps)
        self.resends = 0
        self._pending: list[tuple[int, int, np.ndarray | None, np.ndarray]] = []
        self._rng = np.random.default_rng([int(link.seed), *name.encode()])
        self._higher = np.zeros(prior.traversable.shape, dtype=bool)
        # what a known cell is on the shared map: the truth's traversability, less the bumps
        # the team treats as hazards (heights over ``hazard_m`` above the prior's)
        self._target = truth.traversable.copy()
        if self.elevation is not None and self._true_z is not None:
            self._higher = np.abs(self._true_z - self.elevation) > BUMP_M
            if hazard_m is not None:
                self._target &= ~(self._true_z - self.elevation > hazard_m)
        self._differs = prior.traversable != self._target
        self._disc = None if math.isinf(self.range_m) else disc_cells(self.range_m, truth.dx,
                                                                 truth.dy)

    @property
    def same_as_truth(self) -> bool:
        """Whether the prior already is the ground (nothing to learn)."""
        return not self._differs.any()

    def _sensed(self, xy: np.ndarray) -> np.ndarray | None:
        """Flat indices of the cells one robot at ``xy`` senses (None: every cell)."""
        if self._disc is None:
            return None
        ny, nx = self.truth.traversable.shape
        r0, c0 = int(round(xy[1] / self.truth.dy)), int(round(xy[0] / self.truth.dx))
        r, c = self._disc[0] + r0, self._disc[1] + c0
        near = np.hypot((r * self.truth.dy) - xy[1], (c * self.truth.dx) - xy[0]) <= self.range_m
        ok = near & (r >= 0) & (r < ny) & (c >= 0) & (c < nx)
        return r[ok] * nx + c[ok]

    def step(self, k: int, positions: np.ndarray) -> np.ndarray:
        """Control step k: every robot senses around its position ((N, 2) in [m]) and
        broadcasts; the messages due by step k arrive.

        Returns:
            (M,) flat indices of the cells that the arrived messages turned from traversable
            on the shared map to obstacles (a re-plan may be due).
        """
        for i, xy in enumerate(np.asarray(positions, dtype=float)):
            delay = self.link.delay_steps
            while self.link.loss > 0 and self._rng.random() < self.link.loss:
                delay += 1
                self.resends += 1
            self._pending.append((k + delay, i, self._sensed(xy), xy.copy()))
        due = [m for m in self._pending if m[0] <= k]
        self.bumps = np.zeros(0, dtype=np.intp)
        if not due:
            return np.zeros(0, dtype=np.intp)
        self._pending = [m for m in self._pending if m[0] > k]
        flat_known, flat_map = self.known.reshape(-1), self.traversable.reshape(-1)
        truth = self._target.reshape(-1)
        new, bumps = [], []
        for _, i, cells, xy in due:
            self.messages += 1
            if cells is None:
                cells = np.flatnonzero(~flat_known)
            fresh = cells[~flat_known[cells]]
            flat_known[fresh] = True
            if self.elevation is not None:
                moved = fresh[self._higher.reshape(-1)[fresh]]
                self.elevation.reshape(-1)[moved] = self._true_z.reshape(-1)[moved]
                bumps.append(moved)
            changed = fresh[self._differs.reshape(-1)[fresh]]
            flat_map[changed] = truth[changed]
            new.append(changed[~truth[changed]])
            if self.positions is None:
                self.positions = np.full((len(positions), 2), np.nan)
            self.positions[i] = xy
        self.positions_step = max(m[0] for m in due)
        if bumps:
            self.bumps = np.unique(np.concatenate(bumps))
        return np.unique(np.concatenate(new)) if new else np.zeros(0, dtype=np.intp)

    def shared_ground(self) -> ElevationMap | None:
        """The shared surface (the prior's heights, the truth's where sensed), or None."""
        if self.elevation is None:
            return None
        return ElevationMap(self.elevation.copy(), self.truth.dx, self.truth.dy, "shared")

    def shared_map(self) -> TraversabilityMap:
        """The shared map as a traversability map (a copy: later messages do not change it)."""
        t = self.truth
        slope = np.where(self.known, t.slope_deg, self.prior.slope_deg)
        return TraversabilityMap(slope, self.traversable.copy(), t.dx, t.dy, t.max_slope_deg,
                                 t.patch_half_width)
