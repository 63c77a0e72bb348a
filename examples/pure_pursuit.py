"""Pure pursuit of the plan: each robot steers to the point a look-ahead distance ahead on its path.

A controller of your own, run without editing the package:

    python -m testbed.benchmark --maps 2 --controller pursuit=examples/pure_pursuit.py:make \\
        --out runs/pursuit
    python -m testbed.evaluate --scenario test-1 --controller examples/pure_pursuit.py:make \\
        --out runs/pursuit-test-1

It follows `testbed.control.base.Controller`: ``bind(worlds)`` plans each map once (the same
deterministic plan on every robot, made on the map the team knows), and the bound controller
maps each robot's own observation to its world-frame velocity command. It never senses an
obstacle: it is a baseline to beat, not a method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.planning.guide import Guidance, guide_points


@dataclass(frozen=True, eq=False)
class PurePursuit:
    """Settings: the look-ahead along the path [m] and the cruise speed [m/s]."""

    lookahead_m: float = 2.0
    speed_mps: float = 1.0
    name: str = "pure-pursuit"

    def bind(self, worlds: list) -> Pursuing:
        """Each world's robot paths, (M, N, 2) per episode, planned once."""
        return Pursuing(self, [guide_points(w, Guidance()) for w in worlds])

    def __call__(self, obs: object) -> np.ndarray:
        """Unbound, there is no plan to pursue (the episode runner binds it first)."""
        raise TypeError("bind the controller to its worlds first")


@dataclass(frozen=True, eq=False)
class Pursuing:
    """The bound controller: every robot pursues its own path of its episode's plan."""

    settings: PurePursuit
    paths: list
    name: str = "pure-pursuit"

    def __call__(self, obs: object) -> np.ndarray:
        """(B, N, 2) commands; robot (b, i) reads only its own position and its own path."""
        cmd = np.zeros(obs.position.shape)
        for row, episode in enumerate(obs.episode):
            for i, pts in enumerate(np.moveaxis(self.paths[episode], 1, 0)):
                gap = pts - obs.position[row, i]
                dist = np.hypot(gap[:, 0], gap[:, 1])
                near = int(np.argmin(dist))
                ahead = np.flatnonzero(dist[near:] >= self.settings.lookahead_m)
                goal = gap[near + ahead[0]] if ahead.size else gap[-1]
                length = float(np.hypot(*goal))
                cmd[row, i] = goal / max(length, 1e-9) * min(self.settings.speed_mps, length)
        return cmd


def make() -> PurePursuit:
    """The factory that ``--controller examples/pure_pursuit.py:make`` calls."""
    return PurePursuit()
