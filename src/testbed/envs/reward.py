"""The transport environment's reward: named terms with weights, each reported on its own.

Per agent and control step, the reward is the sum of

- ``progress``: ``weights.progress`` times the decrease of the robot's distance to its own
  target over the step [m];
- ``time``: ``-weights.time`` times the control period [s];
- ``energy``: ``-weights.energy`` times the team's positive actuator work over the step [J],
  shared equally among the robots;
- ``tilt``: ``-weights.tilt`` times the box's tilt over the limit, max(|roll|, |pitch|) less
  ``max_tilt_deg`` where positive [deg];
- ``collision``: ``-weights.collision`` on the step that ends the episode in a collision, an
  exit off the map or a physics failure;
- ``success``: ``+weights.success`` on the step every robot is within tolerance of its target.

The default weights make one metre of progress worth one unit and a collision as bad as ten
metres lost; override any of them by name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from testbed.errors import finite_number

TERMS = ("progress", "time", "energy", "tilt", "collision", "success")
FAILURES = ("collision", "out_of_map", "physics")  # the ends the collision term punishes


@dataclass(frozen=True)
class RewardWeights:
    """The weight of each reward term (see the module docstring); all must be finite and >= 0.

    Attributes:
        progress: Per metre of progress to the robot's own target.
        time: Per second.
        energy: Per joule of actuator work (the robot's share).
        tilt: Per degree over the tilt limit, per step.
        collision: Once, on a collision, an exit off the map or a physics failure.
        success: Once, on success.
    """

    progress: float = 1.0
    time: float = 0.1
    energy: float = 1e-3
    tilt: float = 1.0
    collision: float = 10.0
    success: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            number = finite_number(v)
            if number is None or number < 0:
                raise ValueError(f"reward weight {f.name!r} must be a finite number >= 0, "
                                 f"got {v!r}")

    @classmethod
    def of(cls, overrides: RewardWeights | dict[str, Any] | None) -> RewardWeights:
        """The default weights with ``overrides`` (a dict by term name), or the weights given.

        Raises:
            ValueError: For an unknown term or a bad weight.
        """
        if overrides is None:
            return cls()
        if isinstance(overrides, RewardWeights):
            return overrides
        unknown = sorted(set(overrides) - set(TERMS))
        if unknown:
            raise ValueError(f"unknown reward term {unknown[0]!r} (valid: {', '.join(TERMS)})")
        return cls(**overrides)


def reward_terms(w: RewardWeights, progress_m: np.ndarray, dt: float, energy_j: float,
                 tilt_over_deg: float, reason: str) -> dict[str, np.ndarray]:
    """Each term's (N,) per-agent values for one step.

    Args:
        w: The weights.
        progress_m: (N,) each robot's decrease of its distance to its target [m].
        dt: The control period [s].
        energy_j: The team's actuator work over the step [J] (NaN counts as 0).
        tilt_over_deg: The box's tilt over the limit [deg] (0 if below).
        reason: How the episode ended at this step ("" if it goes on).
    """
    n = progress_m.shape[0]
    ones = np.ones(n)
    energy = 0.0 if not np.isfinite(energy_j) else max(energy_j, 0.0)
    return {
        "progress": w.progress * progress_m,
        "time": -w.time * dt * ones,
        "energy": -w.energy * energy / n * ones,
        "tilt": -w.tilt * max(tilt_over_deg, 0.0) * ones,
        "collision": -w.collision * ones * (reason in FAILURES),
        "success": w.success * ones * (reason == "success"),
    }
