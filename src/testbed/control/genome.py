"""The GA chromosome: 74 genes in [0, 1] decoded into the two FISs of every robot.

Layout, for each FIS in the order (FIS1 target, FIS2 obstacle), 37 genes:

* 10 membership-function genes (20 in all, as the paper):
    - each input (distance, |angle|) has 3 genes -> sorted breakpoints ``p1 <= p2 <= p3`` of
      its universe; terms: low = (-U, 0, p2), mid = (p1, p2, p3), high = (p2, U, 2U), so
      every input in [0, U] fires at least one term;
    - each output (speed, correction angle) has 2 genes -> ``m`` (the mid term's peak) and
      ``w`` (the half-width of every term): low = (-w, 0, w), mid = (m - w, m, m + w),
      high = (V - w, V, V + w). Whole triangles: the low term alone gives exactly 0, so the
      speed can reach zero and the team can stop inside the tolerance.
* 27 rule genes (54 in all): for each of the 3 x 3 = 9 rules (distance term, angle term), a
  speed consequent, an angle consequent (each gene -> term index ``min(int(3 g), 2)``) and
  a rule weight ``g``.

Decoding is a repair by construction: any genome in [0, 1]^74 gives a valid FIS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from testbed.control.fis.evaluate import MamdaniFIS
from testbed.control.fis.structure import FISParams, FISStructure, Variable, grid_antecedents

N_TERMS = 3
TERMS = ("low", "mid", "high")
_MF_GENES = 10  # per FIS
_RULE_GENES = 27  # per FIS
GENES_PER_FIS = _MF_GENES + _RULE_GENES
N_GENES = 2 * GENES_PER_FIS  # 74
_MIN_HALF_WIDTH = 0.05  # smallest output half-width, as a share of the output range [-]
_MAX_HALF_WIDTH = 0.5  # largest output half-width, as a share of the output range [-]


@dataclass(frozen=True)
class Universes:
    """Ranges of the FIS variables.

    Attributes:
        target_distance_m: d_t saturates at this distance, in [m].
        obstacle_distance_m: d_o saturates at this distance, in [m].
        target_speed_mps: Top of FIS1's speed output v_t, in [m/s].
        obstacle_speed_mps: Top of FIS2's speed output v_o, in [m/s].
    """

    target_distance_m: float = 20.0
    obstacle_distance_m: float = 8.0
    target_speed_mps: float = 1.5
    obstacle_speed_mps: float = 4.0


def structures(u: Universes) -> tuple[FISStructure, FISStructure]:
    """The two FIS structures (variables and the full 3 x 3 rule grid)."""
    def one(suffix: str, distance_m: float, speed_mps: float) -> FISStructure:
        return FISStructure(
            inputs=(Variable(f"d_{suffix}", 0.0, distance_m, TERMS),
                    Variable(f"alpha_{suffix}", 0.0, math.pi, TERMS)),
            outputs=(Variable(f"v_{suffix}", 0.0, speed_mps, TERMS),
                     Variable(f"beta_{suffix}", 0.0, math.pi, TERMS)),
            antecedents=grid_antecedents(2, N_TERMS),
        )

    return (one("t", u.target_distance_m, u.target_speed_mps),
            one("o", u.obstacle_distance_m, u.obstacle_speed_mps))


def _input_mfs(g: np.ndarray, top: float) -> np.ndarray:
    """(E, 3) genes -> (E, 3 terms, 3) input triangles over [0, top]."""
    p = np.sort(g, axis=1) * top
    p1, p2, p3 = p[:, 0], p[:, 1], p[:, 2]
    zeros = np.zeros_like(p1)
    low = np.stack([zeros - top, zeros, p2], axis=1)
    mid = np.stack([p1, p2, p3], axis=1)
    high = np.stack([p2, zeros + top, zeros + 2 * top], axis=1)
    return np.stack([low, mid, high], axis=1)


def _output_mfs(g: np.ndarray, top: float) -> np.ndarray:
    """(E, 2) genes -> (E, 3 terms, 3) whole output triangles with peaks 0, m, top."""
    m = g[:, 0] * top
    w = (_MIN_HALF_WIDTH + g[:, 1] * (_MAX_HALF_WIDTH - _MIN_HALF_WIDTH)) * top
    peaks = np.stack([np.zeros_like(m), m, np.full_like(m, top)], axis=1)  # (E, 3)
    return np.stack([peaks - w[:, None], peaks, peaks + w[:, None]], axis=2)


def decode_fis(genes: np.ndarray, structure: FISStructure) -> FISParams:
    """(E, 37) genes of one FIS -> FISParams with batch E."""
    genes = np.clip(np.asarray(genes, dtype=float), 0.0, 1.0)
    d_top, a_top = structure.inputs[0].hi, structure.inputs[1].hi
    v_top, b_top = structure.outputs[0].hi, structure.outputs[1].hi
    input_mfs = np.stack([_input_mfs(genes[:, 0:3], d_top), _input_mfs(genes[:, 3:6], a_top)],
                         axis=1)
    output_mfs = np.stack([_output_mfs(genes[:, 6:8], v_top),
                           _output_mfs(genes[:, 8:10], b_top)], axis=1)
    rules = genes[:, _MF_GENES:].reshape(-1, 9, 3)
    consequents = np.minimum((rules[..., :2] * N_TERMS).astype(int), N_TERMS - 1)
    weights = rules[..., 2]
    return FISParams(input_mfs, output_mfs, consequents, weights)


@dataclass(frozen=True)
class DecodedGenomes:
    """E genomes decoded: FIS1 and FIS2 parameters, each with batch E."""

    target: FISParams
    obstacle: FISParams


def decode(genomes: np.ndarray, u: Universes) -> DecodedGenomes:
    """(E, 74) or (74,) genomes -> both FISs' parameters.

    Raises:
        ValueError: If a genome does not have 74 genes or is not finite.
    """
    g = np.atleast_2d(np.asarray(genomes, dtype=float))
    if g.shape[1] != N_GENES:
        raise ValueError(f"a genome has {N_GENES} genes, got {g.shape[1]}")
    if not np.isfinite(g).all():
        raise ValueError("genome genes must be finite")
    s1, s2 = structures(u)
    return DecodedGenomes(decode_fis(g[:, :GENES_PER_FIS], s1),
                          decode_fis(g[:, GENES_PER_FIS:], s2))


def fis_pair(genome: np.ndarray, u: Universes) -> tuple[MamdaniFIS, MamdaniFIS]:
    """One genome -> its two FISs as MamdaniFIS objects (for export and inspection)."""
    d = decode(genome, u)
    s1, s2 = structures(u)
    return MamdaniFIS(s1, d.target), MamdaniFIS(s2, d.obstacle)


_L, _M, _H = 1 / 6, 1 / 2, 5 / 6  # consequent genes that decode to the low, mid, high term


def expert_genome() -> np.ndarray:
    """A hand-written genome a designer would start from (knowledge-based initialization).

    FIS1: slow down inside about 2 m of the target, turn by about |alpha_t|. FIS2: inside
    about 2 m of an obstacle ahead, push away hard; beside it, push sideways; behind, ignore.
    It is a starting point for the GA, not a tuned controller.
    """
    fis1 = [0.0, 0.1, 0.5, 0.0, 0.25, 0.6, 0.5, 0.45, 0.25, 0.3]
    rules1 = [(_L, _L), (_L, _M), (_L, _H), (_M, _L), (_M, _M), (_M, _H),
              (_H, _L), (_M, _M), (_M, _H)]
    fis2 = [0.1, 0.25, 0.5, 0.0, 0.5, 1.0, 0.25, 0.3, 0.5, 0.3]
    rules2 = [(_H, _H), (_H, _M), (_L, _L), (_M, _M), (_M, _M), (_L, _L),
              (_L, _L), (_L, _L), (_L, _L)]
    genes = fis1 + [g for s, a in rules1 for g in (s, a, 1.0)]
    genes += fis2 + [g for s, a in rules2 for g in (s, a, 1.0)]
    return np.array(genes)


def checked_genome(values: Any, what: str = "a genome") -> np.ndarray:
    """``values`` as one genome: N_GENES numbers in [0, 1].

    Raises:
        ValueError: Naming ``what`` for anything else.
    """
    genome = np.asarray(values, dtype=float)
    if genome.shape != (N_GENES,) or not np.all((genome >= 0.0) & (genome <= 1.0)):
        raise ValueError(f"{what} must be {N_GENES} numbers in [0, 1]")
    return genome


def initial_population(size: int, seed: int, seeded: bool = True,
                       perturbed_share: float = 0.25, sigma: float = 0.1,
                       start: np.ndarray | tuple[float, ...] | None = None) -> np.ndarray:
    """The GA's first generation.

    With ``seeded``: the expert genome (or ``start``, a warm start from a trained genome),
    ``perturbed_share`` of the population as Gaussian perturbations of it (clipped to
    [0, 1]), and uniform random genomes for the rest. Otherwise all uniform random. Seeded,
    so the same seed gives the same population.
    """
    rng = np.random.default_rng([seed, 7919])
    pop = rng.random((size, N_GENES))
    if seeded:
        first = expert_genome() if start is None else checked_genome(start, "a first genome")
        n_pert = int(round(perturbed_share * size))
        pop[0] = first
        noise = rng.normal(0.0, sigma, size=(n_pert, N_GENES))
        pop[1:1 + n_pert] = np.clip(first + noise, 0.0, 1.0)
    return pop
