"""Breeding: DEAP's tournament selection and two-point crossover, and an adaptive feasible
mutation in the spirit of MATLAB's ``mutationadaptfeasible``."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np
from deap import tools

from testbed.training.ga.config import Evaluation, GAConfig, GAState


def adaptive_feasible_mutation(
    parent: np.ndarray, step: float, rng: np.random.Generator
) -> np.ndarray:
    """Move a genome by ``step`` along a random direction, staying inside [0, 1]^G.

    In the spirit of MATLAB's ``mutationadaptfeasible`` (the step length is adapted by
    :func:`run_ga`; here it is given):

    1. Draw ``d ~ N(0, I)`` and scale it to unit root-mean-square, so ``step * d`` changes a
       gene by ``step`` on average (RMS), whatever G is.
    2. Make the direction feasible: each component whose full move ``step * d_i`` would leave
       [0, 1] is pointed towards the farther bound of its gene instead (its sign is chosen,
       its size kept). This is the analogue of MATLAB's tangent-cone directions at (nearly)
       active bounds: a genome sitting on a bound is always moved into the box, never stuck.
    3. Shrink the step along the (feasible) direction to the largest length that stays inside
       the box: ``t = min(step, min_i room_i / |d_i|)``, where ``room_i`` is the distance from
       gene i to the bound it moves towards. Since every room is >= 0.5 for components
       redirected in step 2, ``t > 0`` whenever ``step > 0``.
    4. Return ``parent + t * d``; coordinates are never clipped individually (a final
       ``clip`` only removes float rounding of the last ulp).

    Args:
        parent: Genome with values in [0, 1]; not modified.
        step: RMS step length per gene (>= 0); 0 returns a copy of ``parent``.
        rng: Source of the random direction.

    Returns:
        The child genome (a new array), within [0, 1]^G, with RMS displacement <= ``step``.

    Raises:
        ValueError: ``parent`` has values outside [0, 1] or ``step`` is negative/non-finite.
    """
    x = np.array(parent, dtype=float)
    if x.size and not (np.all(x >= 0.0) and np.all(x <= 1.0)):
        raise ValueError("parent genome must lie within [0, 1]")
    if not (math.isfinite(step) and step >= 0.0):
        raise ValueError(f"step must be finite and >= 0, got {step}")
    if step == 0.0 or x.size == 0:
        return x
    d = rng.standard_normal(x.shape)
    rms = math.sqrt(float(np.mean(d * d)))
    if rms == 0.0:
        return x
    d /= rms
    room_up = 1.0 - x
    room_down = x
    moved = x + step * d
    leaves = (moved > 1.0) | (moved < 0.0)
    magnitude = np.abs(d)
    towards_far_bound = np.where(room_up >= room_down, magnitude, -magnitude)
    d = np.where(leaves, towards_far_bound, d)
    room = np.where(d > 0.0, room_up, room_down)
    moving = d != 0.0
    t = step
    if np.any(moving):
        t = min(step, float(np.min(room[moving] / np.abs(d[moving]))))
    return np.clip(x + t * d, 0.0, 1.0)


@dataclass(slots=True)
class _Candidate:
    """Handle passed to ``deap.tools.selTournament``: DEAP maximises ``score = -fitness``."""

    index: int
    score: float


def rank_value(evaluation: Evaluation) -> float:
    return math.inf if math.isnan(evaluation.fitness) else evaluation.fitness


def breed(
    genomes: np.ndarray,
    ranks: np.ndarray,
    config: GAConfig,
    n_children: int,
    step: float,
    np_rng: np.random.Generator,
) -> np.ndarray:
    """Breed ``n_children`` genomes; uses the global ``random`` stream (DEAP) and ``np_rng``."""
    n_genes = genomes.shape[1]
    candidates = [_Candidate(i, -float(r)) for i, r in enumerate(ranks)]
    chosen = tools.selTournament(candidates, n_children, config.tournament_size, fit_attr="score")
    parents = [c.index for c in chosen]
    children: list[tuple[list[float], tuple[int, ...]]] = []
    for k in range(0, n_children, 2):
        if k + 1 == n_children:  # unpaired last child: a copy, hence always mutated below
            children.append((genomes[parents[k]].tolist(), (parents[k],)))
            continue
        pair = (parents[k], parents[k + 1])
        first, second = genomes[pair[0]].tolist(), genomes[pair[1]].tolist()
        if random.random() < config.crossover_prob and n_genes >= 2:
            tools.cxTwoPoint(first, second)
        children += [(first, pair), (second, pair)]
    out = np.empty((n_children, n_genes))
    for j, (genes, parent_ids) in enumerate(children):
        child = np.asarray(genes, dtype=float)
        mutate = random.random() < config.mutation_prob  # always drawn: a fixed stream layout
        if mutate or any(np.array_equal(child, genomes[p]) for p in parent_ids):
            child = adaptive_feasible_mutation(child, step, np_rng)
        out[j] = child
    return out


def breed_in_own_stream(state: GAState, config: GAConfig, n_children: int) -> np.ndarray:
    """Run :func:`breed` with the run's own ``random`` state swapped into the global module.

    The caller's global ``random`` state is restored afterwards, so evaluate functions and
    callbacks that use ``random`` cannot change the GA's trajectory (and vice versa).
    """
    ranks = np.array([rank_value(e) for e in state.evaluations])
    saved = random.getstate()
    random.setstate(state.random_state)
    try:
        children = breed(state.genomes, ranks, config, n_children, state.step, state.np_rng)
        state.random_state = random.getstate()
    finally:
        random.setstate(saved)
    return children
