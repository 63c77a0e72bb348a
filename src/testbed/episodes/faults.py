"""Injected faults: noisy or late sensing, a dead robot, a stuck command (``--fault KIND[=VALUE]``).

A fault acts between the simulation and the controllers, the same way for every controller:

- ``distance-noise=SIGMA_M``: Gaussian noise of that standard deviation on every sensed
  distance (to the target and to the nearest obstacle; never below 0);
- ``angle-noise=SIGMA_DEG``: Gaussian noise on every sensed angle (to the target and to the
  nearest obstacle);
- ``dead-robot``: one robot's command is zero from the onset on (its actuators then hold it
  still against the others);
- ``stuck-command``: one robot's command stays what it was at the onset;
- ``delay=STEPS``: every robot senses what it would have sensed that many control steps
  earlier (the first observation before then).

The noisy sensed points (target, obstacle) move with their distance and angle, so a controller
that reads the points sees the same error as one that reads distances and angles; the error on
the target channel is also handed on (``Observation.target_error``), so that a guided robot,
which steers to a point of its own path, senses that point as badly. The collision rule and
every recorded distance stay exact. The faulty robot and the onset (uniform over the first
quarter of the time limit, so that it strikes in nearly every run) are drawn per episode from
the run's seed and the scenario's name, and the noise from its own stream per episode, so a
result does not depend on how episodes are batched or on which executor runs them.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from testbed.control.sensing import Observation, wrap_angle
from testbed.errors import finite_number

if TYPE_CHECKING:
    from testbed.sim.world import World

_VALUED = {"distance-noise": "SIGMA_M", "angle-noise": "SIGMA_DEG", "delay": "STEPS"}
FAULT_KINDS = ("distance-noise", "angle-noise", "dead-robot", "stuck-command", "delay")
ONSET_SHARE = 0.25  # the onset is uniform over this share of the time limit


@dataclass(frozen=True)
class Fault:
    """One kind of fault and its size.

    Attributes:
        kind: One of `FAULT_KINDS`.
        value: Its size (metres, degrees or control steps); 0 for the kinds without one.
    """

    kind: str
    value: float = 0.0

    @classmethod
    def parse(cls, text: str) -> Fault:
        """From ``KIND[=VALUE]``.

        Raises:
            ValueError: For an unknown kind or a bad or missing value (naming it).
        """
        kind, sep, raw = text.strip().partition("=")
        kind = kind.strip()
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {kind!r} (valid: {', '.join(FAULT_KINDS)})")
        if kind not in _VALUED:
            if sep:
                raise ValueError(f"fault {kind!r} takes no value, got {raw!r}")
            return cls(kind)
        value = finite_number(_number(raw)) if sep else None
        if value is None or value <= 0:
            raise ValueError(f"fault {kind!r} needs {kind}={_VALUED[kind]} with a finite "
                             f"value > 0, got {text.strip()!r}")
        if kind == "delay" and not float(value).is_integer():
            raise ValueError(f"fault 'delay' needs a whole number of control steps, got {raw!r}")
        return cls(kind, float(value))

    def label(self) -> str:
        """``KIND`` or ``KIND=VALUE``, as parsed."""
        return self.kind if self.kind not in _VALUED else f"{self.kind}={self.value:g}"


def _number(raw: str) -> float | None:
    try:
        return float(raw)
    except ValueError:
        return None


def fault_draw(seed: int, scenario: str, n_robots: int, max_time_s: float
               ) -> tuple[int, float]:
    """The faulty robot and the onset time [s] of one episode (see the module docstring)."""
    rng = np.random.default_rng([int(seed), zlib.crc32(scenario.encode()), 0])
    return int(rng.integers(n_robots)), float(rng.uniform(0.0, ONSET_SHARE * max_time_s))


def fault_record(fault: Fault, seed: int, world: World) -> dict[str, Any]:
    """What a result records of its fault: the fault, its seed, and (for the kinds that
    strike one robot) the robot and the onset time."""
    doc: dict[str, Any] = {"fault": fault.label(), "fault_seed": int(seed)}
    if fault.kind in ("dead-robot", "stuck-command"):
        robot, onset = fault_draw(seed, world.scenario.name, world.n_robots,
                                  world.scenario.limits.max_time_s)
        dt = world.scenario.simulation.control_dt_s
        doc.update(robot=robot, onset_s=_onset_step(onset, dt) * dt)
    return doc


class FaultInjector:
    """Applies one fault to a batch of episodes, step by step (`run_episodes` drives it).

    Args:
        fault: The fault.
        seed: The run's seed.
        scenarios: Each episode's scenario name.
        n_robots: Robots per team.
        max_time_s: Each episode's time limit in [s].
        dt: The control period in [s].
    """

    def __init__(self, fault: Fault, seed: int, scenarios: Sequence[str], n_robots: int,
                 max_time_s: Sequence[float], dt: float) -> None:
        self.fault = fault
        draws = [fault_draw(seed, s, n_robots, t) for s, t in zip(scenarios, max_time_s,
                                                                     strict=True)]
        self.robot = np.array([r for r, _ in draws], dtype=np.intp)
        self.onset_step = np.array([_onset_step(t, dt) for _, t in draws])
        self.noise = [np.random.default_rng([int(seed), zlib.crc32(s.encode()), 1])
                      for s in scenarios]
        self.held = np.zeros((len(scenarios), 2))  # (B, 2) a stuck robot's command
        self.past: deque[Observation] = deque(maxlen=int(fault.value) + 1 if
                                              fault.kind == "delay" else 1)

    def sense(self, obs: Observation) -> Observation:
        """What the robots sense: the observation, noisy or late."""
        kind = self.fault.kind
        if kind == "delay":
            self.past.append(obs)
            old = self.past[0]
            rows = np.searchsorted(old.episode, obs.episode)  # running now, so running then
            return replace(old.subset(rows), time_s=obs.time_s)
        if kind not in ("distance-noise", "angle-noise"):
            return obs
        draws = np.stack([self.noise[e].standard_normal((obs.position.shape[1], 2))
                          for e in obs.episode]) if len(obs.episode) else np.zeros(
                              (0, obs.position.shape[1], 2))
        sd = self.fault.value if kind == "distance-noise" else math.radians(self.fault.value)
        d_t, a_t = obs.target_distance, obs.target_angle
        d_o, a_o = obs.obstacle_distance, obs.obstacle_angle
        if kind == "distance-noise":
            d_t, d_o = np.maximum(d_t + sd * draws[..., 0], 0.0), np.maximum(
                d_o + sd * draws[..., 1], 0.0)
        else:
            a_t, a_o = wrap_angle(a_t + sd * draws[..., 0]), wrap_angle(a_o + sd * draws[..., 1])
        error = np.stack([d_t - obs.target_distance, wrap_angle(a_t - obs.target_angle)], -1)
        return replace(obs, target_distance=d_t, target_angle=a_t, obstacle_distance=d_o,
                       obstacle_angle=a_o, target=_point(obs, d_t, a_t),
                       obstacle=_point(obs, d_o, a_o), target_error=error)

    def act(self, cmd: np.ndarray, rows: np.ndarray, step: int) -> np.ndarray:
        """The commands the robots of the running episodes ``rows`` carry out at ``step``."""
        kind = self.fault.kind
        if kind not in ("dead-robot", "stuck-command"):
            return cmd
        out = cmd.copy()
        hit = self.onset_step[rows] <= step
        robot = self.robot[rows]
        if kind == "stuck-command":
            first = self.onset_step[rows] == step
            self.held[rows[first]] = cmd[first, robot[first]]
        which = np.flatnonzero(hit)
        out[which, robot[which]] = 0.0 if kind == "dead-robot" else self.held[rows[which]]
        return out


def _onset_step(onset_s: float, dt: float) -> int:
    """The first control step at or after the onset."""
    return math.ceil(onset_s / dt - 1e-9)


def _point(obs: Observation, distance: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """The point at that distance and angle from each robot's position and heading."""
    bearing = obs.heading + angle
    return obs.position + distance[..., None] * np.stack([np.cos(bearing), np.sin(bearing)],
                                                         axis=-1)
