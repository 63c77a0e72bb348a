"""The genetic fuzzy controller: two Mamdani FISs per robot (paper Section 3, Eqs. 6-9).

Each robot evaluates, from its own observation only:

* FIS1 (d_t, |alpha_t|) -> (v_t, beta_t) and FIS2 (d_o, |alpha_o|) -> (v_o, beta_o);
* its command ``v_t [cos(rho + s_t beta_t), sin(...)] + v_o [cos(rho - s_o beta_o), sin(...)]``
  where rho is the robot's heading (see `testbed.sensing`) and ``s = sign(alpha)``
  (+1 at alpha = 0).

Reading of the paper: its alpha is the unsigned arccos angle, so a correction beta cannot
say which way to turn. We feed the FISs ``|alpha|`` and mirror the output: FIS1 turns
towards the target's side, FIS2 turns away from the obstacle's side (beta_o = pi - |alpha_o|
points straight away). The rule base is thus left-right symmetric, as the task is. Where no
rule fires, a FIS outputs 0 speed (that robot's term of the command vanishes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from testbed.control.fis.evaluate import evaluate_many
from testbed.control.fis.structure import FISParams
from testbed.control.genome import DecodedGenomes, Universes, decode, structures
from testbed.control.sensing import Observation


def _sign(a: np.ndarray) -> np.ndarray:
    return np.where(a < 0, -1.0, 1.0)


def _take(p: FISParams, rows: np.ndarray) -> FISParams:
    """The parameter rows of some episodes."""
    return FISParams(*(a[rows] for a in (p.input_mfs, p.output_mfs, p.consequents,
                                         p.weights)))


def _repeat_rows(p: FISParams, n: int) -> FISParams:
    """Each of the E parameter rows repeated n times (E*n rows: episode-major, then robot)."""
    return FISParams(*(np.repeat(a, n, axis=0)
                       for a in (p.input_mfs, p.output_mfs, p.consequents, p.weights)))


@dataclass(frozen=True, eq=False)
class GFSController:
    """Genetic fuzzy controller for B episodes; genome row e drives episode e (or all, if 1).

    Attributes:
        genomes: (E, 74) genomes in [0, 1]; E == 1 or E == number of episodes.
        universes: Variable ranges.
    """

    genomes: np.ndarray
    universes: Universes = field(default_factory=Universes)
    name: str = "gfs"

    def __post_init__(self) -> None:
        g = np.atleast_2d(np.asarray(self.genomes, dtype=float))
        object.__setattr__(self, "genomes", g)
        object.__setattr__(self, "_decoded", decode(g, self.universes))
        object.__setattr__(self, "_structures", structures(self.universes))
        object.__setattr__(self, "_rows", {})

    @property
    def decoded(self) -> DecodedGenomes:
        """The FIS parameters of every genome."""
        return self._decoded  # type: ignore[attr-defined]

    def _row_params(self, episodes: np.ndarray, n: int) -> FISParams:
        """Stacked per-robot parameters of the given episodes: FIS1 rows, then FIS2 rows.

        Cached for the last set of episodes (it changes only when an episode ends).
        """
        key = (episodes.tobytes(), n)
        cache: dict = self._rows  # type: ignore[attr-defined]
        if key not in cache:
            e = self.genomes.shape[0]
            if e > 1 and episodes.size and episodes.max() >= e:
                raise ValueError(f"{e} genomes cannot drive episode {int(episodes.max())}")
            genome_rows = episodes if e > 1 else np.zeros_like(episodes)  # one genome drives all
            cache.clear()
            cache[key] = FISParams.stack([
                _repeat_rows(_take(self.decoded.target, genome_rows), n),
                _repeat_rows(_take(self.decoded.obstacle, genome_rows), n)])
        return cache[key]

    def fis_outputs(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Raw FIS outputs (B*N, 2) each: (v_t, beta_t) and (v_o, beta_o).

        Both FISs of every robot are evaluated in one batched call.
        """
        b, n = obs.target_distance.shape
        s1, s2 = self._structures  # type: ignore[attr-defined]
        x1, x2 = np.empty((b * n, 2)), np.empty((b * n, 2))
        x1[:, 0], x1[:, 1] = obs.target_distance.ravel(), np.abs(obs.target_angle).ravel()
        x2[:, 0] = np.where(np.isfinite(obs.obstacle_distance), obs.obstacle_distance,
                            s2.inputs[0].hi).ravel()
        x2[:, 1] = np.abs(obs.obstacle_angle).ravel()
        (y1, _), (y2, _) = evaluate_many((s1, s2), self._row_params(obs.episode, n),
                                         (x1, x2), default=0.0)
        return y1, y2

    def __call__(self, obs: Observation, heed: np.ndarray | None = None) -> np.ndarray:
        """(B, N, 2) world-frame velocity commands, each robot from its own row of obs.

        ``heed``, (B, N) bool, drops FIS2's term of the robots where it is False.
        """
        b, n = obs.target_distance.shape
        y1, y2 = self.fis_outputs(obs)
        rho = obs.heading.ravel()
        v_t, beta_t = np.maximum(y1[:, 0], 0.0), y1[:, 1]
        v_o, beta_o = np.maximum(y2[:, 0], 0.0), y2[:, 1]
        if heed is not None:
            v_o = np.where(np.asarray(heed).ravel(), v_o, 0.0)
        dir_t = rho + _sign(obs.target_angle.ravel()) * beta_t
        dir_o = rho - _sign(obs.obstacle_angle.ravel()) * beta_o
        out = np.empty((b, n, 2))
        out[..., 0] = (v_t * np.cos(dir_t) + v_o * np.cos(dir_o)).reshape(b, n)
        out[..., 1] = (v_t * np.sin(dir_t) + v_o * np.sin(dir_o)).reshape(b, n)
        return out
