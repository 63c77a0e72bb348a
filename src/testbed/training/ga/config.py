"""The GA's settings, records and results, and the state that a checkpoint holds."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class GAConfig:
    """Settings of :func:`run_ga`.

    Generation 0 is the evaluation of the initial population; every later generation keeps the
    elites and breeds ``population - n_elite`` new individuals, which are the only ones
    evaluated. Breeding: tournament selection of parents, pairwise two-point crossover
    (``deap.tools.cxTwoPoint``), then :func:`adaptive_feasible_mutation`. A child that
    crossover left identical to one of its parents (not crossed, crossed with an identical
    parent, or the unpaired last child) is always mutated, so no evaluation is spent on a clone.

    Attributes:
        population: Individuals per generation (>= 2).
        generations: Maximum number of bred generations after generation 0 (>= 0).
        stall_generations: Stop after this many consecutive generations without improvement of
            the best fitness (see :data:`IMPROVEMENT_RTOL`) (>= 1).
        elite_ratio: Fraction of the population copied unchanged (with their cached fitness)
            into the next generation, in [0, 1). The elite count is
            ``ceil(elite_ratio * population)`` (a tolerance of 1e-9 absorbs float error, so
            0.2 * 10 gives 2), capped at ``population - 1``; any positive ratio keeps >= 1.
            Default 0.2: 13 of 64 survive, 51 evaluations per generation.
        tournament_size: Aspirants per tournament (>= 1). 3 is mild selection pressure.
        crossover_prob: Probability that a pair of selected parents is crossed (two-point).
        mutation_prob: Probability that a crossed child is also mutated (a child identical to a
            parent is always mutated). Default 0.2: with ``crossover_prob=0.8`` about
            0.2 + 0.8 * 0.2 = 36 % of the children are mutated, the rest recombine.
        mutation_step: Initial step length of the mutation, as the root-mean-square change per
            gene in genome units ([0, 1] range). 0.1 is a tenth of a gene's range.
        min_step: Lower limit of the adapted step (> 0). Default 1e-3 keeps a minimum of search.
        max_step: Upper limit of the adapted step. Default 0.2 (twice the initial step):
            improvements of the best often come from crossover, which keeps doubling the step,
            and much larger moves of every gene at once are close to a fresh random genome.
        step_increase: Step factor after a generation that improved the best fitness (>= 1).
        step_decrease: Step factor after a generation that did not (in (0, 1]).
        seed: Seed of Python's ``random`` stream (used by DEAP) and of the NumPy generator
            (initial population and mutation directions) (>= 0).
        chunk_size: Largest number of genomes evaluated together in one call of ``evaluate``
            (>= 1); it bounds a worker's memory. The genomes to evaluate are split into
            ``max(ceil(n / chunk_size), executor.n_workers)`` contiguous, nearly equal chunks
            (at most n): one chunk per worker, so a serial run steps all of a generation's
            episodes in one lockstep batch and pays the per-step Python cost once. The
            result does not depend on the chunking as long as ``evaluate`` gives each genome
            the same value in any chunk, which the training objective does bitwise (its
            episodes do not depend on the rest of their batch; see `testbed.episode`).
    """

    population: int = 64
    generations: int = 100
    stall_generations: int = 20
    elite_ratio: float = 0.2
    tournament_size: int = 3
    crossover_prob: float = 0.8
    mutation_prob: float = 0.2
    mutation_step: float = 0.1
    min_step: float = 1e-3
    max_step: float = 0.2
    step_increase: float = 2.0
    step_decrease: float = 0.5
    seed: int = 0
    chunk_size: int = 128

    def __post_init__(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise ValueError(f"GAConfig: {message}")

        for name in ("population", "generations", "stall_generations", "tournament_size", "seed",
                     "chunk_size"):
            value = getattr(self, name)
            need(
                isinstance(value, int | np.integer) and not isinstance(value, bool),
                f"{name} must be an integer, got {value!r}",
            )
        need(self.population >= 2, f"population must be >= 2, got {self.population}")
        need(self.generations >= 0, f"generations must be >= 0, got {self.generations}")
        need(self.stall_generations >= 1, "stall_generations must be >= 1")
        need(self.tournament_size >= 1, "tournament_size must be >= 1")
        need(self.seed >= 0, f"seed must be >= 0, got {self.seed}")
        need(self.chunk_size >= 1, f"chunk_size must be >= 1, got {self.chunk_size}")
        need(
            0.0 <= self.elite_ratio < 1.0, f"elite_ratio must be in [0, 1), got {self.elite_ratio}"
        )
        for name in ("crossover_prob", "mutation_prob"):
            value = getattr(self, name)
            need(0.0 <= value <= 1.0, f"{name} must be in [0, 1], got {value}")
        need(
            0.0 < self.min_step <= self.mutation_step <= self.max_step,
            "need 0 < min_step <= mutation_step <= max_step, got "
            f"{self.min_step}, {self.mutation_step}, {self.max_step}",
        )
        need(self.step_increase >= 1.0, f"step_increase must be >= 1, got {self.step_increase}")
        need(
            0.0 < self.step_decrease <= 1.0,
            f"step_decrease must be in (0, 1], got {self.step_decrease}",
        )

    @property
    def n_elite(self) -> int:
        """Number of elites copied unchanged into each new generation."""
        count = math.ceil(self.elite_ratio * self.population - 1e-9)
        return max(0, min(self.population - 1, count))


@dataclass(frozen=True)
class Evaluation:
    """Fitness of one genome (lower is better) and the named terms it is made of.

    Attributes:
        fitness: The value the GA minimises. NaN ranks as +inf (worst).
        terms: Named fitness terms; their sum should equal ``fitness`` (the caller's
            responsibility; :meth:`from_terms` builds a consistent one).
        physics_s: Seconds of ``mj_step`` spent on it, wherever it ran (a chunk's share; 0
            when not measured): what a training's wall / physics ratio is made of. Not part
            of its value (not compared).
    """

    fitness: float
    terms: Mapping[str, float] = field(default_factory=dict)
    physics_s: float = field(default=0.0, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fitness", float(self.fitness))
        object.__setattr__(self, "physics_s", float(self.physics_s))
        object.__setattr__(self, "terms", {str(k): float(v) for k, v in self.terms.items()})

    @classmethod
    def from_terms(cls, terms: Mapping[str, float]) -> Evaluation:
        """Build an evaluation whose fitness is the sum of ``terms``."""
        return cls(fitness=math.fsum(float(v) for v in terms.values()), terms=terms)


EvaluateChunk = Callable[[np.ndarray], Sequence[Evaluation]]
"""Evaluates a ``(K, G)`` chunk of genomes and returns K evaluations in the same order."""


@dataclass(frozen=True)
class GenerationRecord:
    """Summary of one generation (generation 0 is the initial population).

    Attributes:
        generation: Generation index.
        best_fitness: Best fitness found so far.
        mean_fitness: Mean fitness of this generation's population over finite values
            (NaN if none is finite).
        best_terms: Terms of the best-so-far evaluation.
        evaluations: Genomes evaluated in this generation (elites are not re-evaluated).
        total_evaluations: Genomes evaluated since the start of the run.
        wall_s: Wall time of this generation (breeding and evaluation), in seconds.
        evals_per_s: ``evaluations / wall_s``.
        mutation_step: Mutation step used to breed this generation (the initial step for
            generation 0).
        stall: Consecutive generations without improvement, after this one.
    """

    generation: int
    best_fitness: float
    mean_fitness: float
    best_terms: Mapping[str, float]
    evaluations: int
    total_evaluations: int
    wall_s: float
    evals_per_s: float
    mutation_step: float
    stall: int

    def to_json_dict(self) -> dict[str, Any]:
        """The record as JSON-safe values (non-finite floats become ``None``)."""
        return {
            "generation": self.generation,
            "best_fitness": _json_float(self.best_fitness),
            "mean_fitness": _json_float(self.mean_fitness),
            "best_terms": {k: _json_float(v) for k, v in self.best_terms.items()},
            "evaluations": self.evaluations,
            "total_evaluations": self.total_evaluations,
            "wall_s": _json_float(self.wall_s),
            "evals_per_s": _json_float(self.evals_per_s),
            "mutation_step": _json_float(self.mutation_step),
            "stall": self.stall,
        }


@dataclass(frozen=True)
class GAResult:
    """Outcome of :func:`run_ga`.

    Attributes:
        best_genome: Best genome found, shape ``(G,)``, values in [0, 1].
        best_evaluation: Its evaluation.
        history: One record per generation, generation 0 first.
        stopped_because: ``"generations"`` (limit reached; takes precedence) or ``"stall"``.
        generations_run: Index of the last generation (number of bred generations).
        population: The last generation's genomes, shape ``(population, G)`` (a curriculum's
            next stage starts from them).
    """

    best_genome: np.ndarray
    best_evaluation: Evaluation
    history: tuple[GenerationRecord, ...]
    stopped_because: str
    generations_run: int
    population: np.ndarray | None = None


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass
class GAState:
    """Mutable state of a run; everything needed to continue it exactly."""

    generation: int
    genomes: np.ndarray
    evaluations: list[Evaluation]
    best_genome: np.ndarray
    best_evaluation: Evaluation
    stall: int
    step: float
    random_state: Any
    np_rng: np.random.Generator
    history: list[GenerationRecord]
    total_evaluations: int
