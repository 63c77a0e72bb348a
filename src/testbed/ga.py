"""Elitist genetic algorithm (DEAP operators, adaptive feasible mutation) with checkpoint/resume."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from deap import tools

from testbed.checkpoint import (
    NUMPY_PICKLE_GLOBALS,
    CheckpointError,
    atomic_pickle,
    atomic_write_text,
    load_pickle,
)
from testbed.executors import Executor, SerialExecutor

__all__ = [
    "CHECKPOINT_NAME",
    "IMPROVEMENT_RTOL",
    "LOG_NAME",
    "EvaluateChunk",
    "Evaluation",
    "GAConfig",
    "GAResult",
    "GenerationRecord",
    "adaptive_feasible_mutation",
    "run_ga",
]

CHECKPOINT_NAME = "checkpoint.pkl"
"""File name of the checkpoint inside ``run_dir``."""
LOG_NAME = "log.jsonl"
"""File name of the per-generation JSON-lines log inside ``run_dir``."""
IMPROVEMENT_RTOL = 1e-12
"""A new best must satisfy ``new < best - IMPROVEMENT_RTOL * abs(best)`` to count as improvement."""

_CHECKPOINT_FORMAT = "testbed.ga.checkpoint"
# the globals a checkpoint may name (anything else is refused before it can run)
_CHECKPOINT_GLOBALS = NUMPY_PICKLE_GLOBALS | {
    ("testbed.ga", name) for name in ("GAConfig", "Evaluation", "GenerationRecord")}
_CHECKPOINT_VERSION = 1
# Config fields that only decide when to stop, or how a generation is split into batches
# (results do not depend on it); they may change on resume (e.g. to extend a run).
_RESUME_FREE_FIELDS = frozenset({"generations", "stall_generations", "chunk_size"})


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
    """

    fitness: float
    terms: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fitness", float(self.fitness))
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
    """

    best_genome: np.ndarray
    best_evaluation: Evaluation
    history: tuple[GenerationRecord, ...]
    stopped_because: str
    generations_run: int


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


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


@dataclass
class _State:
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


@dataclass(slots=True)
class _Candidate:
    """Handle passed to ``deap.tools.selTournament``: DEAP maximises ``score = -fitness``."""

    index: int
    score: float


def _rank_value(evaluation: Evaluation) -> float:
    return math.inf if math.isnan(evaluation.fitness) else evaluation.fitness


def _improves(new: float, best: float) -> bool:
    if not math.isfinite(best):
        return new < best
    return new < best - IMPROVEMENT_RTOL * abs(best)


def _evaluate(evaluate: EvaluateChunk, genomes: np.ndarray, executor: Executor,
              chunk_size: int) -> list[Evaluation]:
    """Evaluate rows of ``genomes`` in contiguous chunks, one per worker at least, in order."""
    n = len(genomes)
    if n == 0:
        return []
    n_chunks = min(n, max(1, math.ceil(n / chunk_size), executor.n_workers))
    chunks = [chunk.copy() for chunk in np.array_split(genomes, n_chunks)]
    results = executor.map_chunks(evaluate, chunks)
    if len(results) != len(chunks):
        raise ValueError(f"executor returned {len(results)} results for {len(chunks)} chunks")
    flat: list[Evaluation] = []
    for chunk, result in zip(chunks, results, strict=True):
        result = list(result)
        if len(result) != len(chunk):
            raise ValueError(
                f"evaluate returned {len(result)} evaluations for a chunk of {len(chunk)} genomes"
            )
        for item in result:
            if not isinstance(item, Evaluation):
                raise TypeError(f"evaluate must return Evaluation objects, got {type(item)!r}")
        flat.extend(result)
    return flat


def _breed(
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


def _breed_in_own_stream(state: _State, config: GAConfig, n_children: int) -> np.ndarray:
    """Run :func:`_breed` with the run's own ``random`` state swapped into the global module.

    The caller's global ``random`` state is restored afterwards, so evaluate functions and
    callbacks that use ``random`` cannot change the GA's trajectory (and vice versa).
    """
    ranks = np.array([_rank_value(e) for e in state.evaluations])
    saved = random.getstate()
    random.setstate(state.random_state)
    try:
        children = _breed(state.genomes, ranks, config, n_children, state.step, state.np_rng)
        state.random_state = random.getstate()
    finally:
        random.setstate(saved)
    return children


def _record(state: _State, n_evaluated: int, wall_s: float, step_used: float) -> GenerationRecord:
    fitness = np.array([e.fitness for e in state.evaluations])
    finite = fitness[np.isfinite(fitness)]
    return GenerationRecord(
        generation=state.generation,
        best_fitness=state.best_evaluation.fitness,
        mean_fitness=float(np.mean(finite)) if finite.size else math.nan,
        best_terms=dict(state.best_evaluation.terms),
        evaluations=n_evaluated,
        total_evaluations=state.total_evaluations,
        wall_s=wall_s,
        evals_per_s=n_evaluated / wall_s if wall_s > 0 else math.inf,
        mutation_step=step_used,
        stall=state.stall,
    )


def _initial_genomes(
    config: GAConfig, n_genes: int, initial: np.ndarray | None, rng: np.random.Generator
) -> np.ndarray:
    if initial is None:
        return rng.random((config.population, n_genes))
    given = np.array(initial, dtype=float, ndmin=2)
    if given.ndim != 2 or given.shape[1] != n_genes or len(given) > config.population:
        raise ValueError(
            f"initial_population must have shape (k, {n_genes}) with k <= "
            f"{config.population}, got {given.shape}"
        )
    if not (np.all(given >= 0.0) and np.all(given <= 1.0)):
        raise ValueError("initial_population values must lie within [0, 1]")
    fill = rng.random((config.population - len(given), n_genes))
    return np.vstack([given, fill])


def _checkpoint_payload(state: _State, config: GAConfig, n_genes: int) -> dict[str, Any]:
    bit_generator = state.np_rng.bit_generator
    return {
        "format": _CHECKPOINT_FORMAT,
        "version": _CHECKPOINT_VERSION,
        "config": config,
        "n_genes": n_genes,
        "generation": state.generation,
        "population": state.genomes,
        "evaluations": list(state.evaluations),
        "best_genome": state.best_genome,
        "best_evaluation": state.best_evaluation,
        "stall": state.stall,
        "mutation_step": state.step,
        "random_state": state.random_state,
        "numpy_bit_generator": type(bit_generator).__name__,
        "numpy_state": bit_generator.state,
        "history": tuple(state.history),
        "total_evaluations": state.total_evaluations,
    }


def _check_state(state: _State, config: GAConfig, n_genes: int) -> None:
    """Refuse a checkpoint whose values could not have been written by a run (ValueError)."""
    def genomes_ok(g: np.ndarray) -> bool:
        return bool(np.isfinite(g).all() and (g >= 0.0).all() and (g <= 1.0).all())

    if not genomes_ok(state.genomes):
        raise ValueError("population genes must be finite and in [0, 1]")
    if state.best_genome.shape != (n_genes,) or not genomes_ok(state.best_genome):
        raise ValueError(f"best genome must have {n_genes} genes in [0, 1]")
    if not all(isinstance(e, Evaluation) for e in (*state.evaluations, state.best_evaluation)):
        raise ValueError("evaluations must be Evaluation records")
    if not all(isinstance(r, GenerationRecord) for r in state.history):
        raise ValueError("history must hold GenerationRecord entries")
    if min(state.generation, state.stall, state.total_evaluations) < 0:
        raise ValueError("generation, stall and total evaluations must be >= 0")
    if not config.min_step <= state.step <= config.max_step:
        raise ValueError(f"mutation step {state.step} is outside [{config.min_step}, "
                         f"{config.max_step}]")
    try:
        random.Random().setstate(state.random_state)
    except (TypeError, ValueError, IndexError):
        raise ValueError("the random-number state is malformed") from None


def _load_checkpoint(path: Path, config: GAConfig, n_genes: int) -> _State:
    payload = load_pickle(path, _CHECKPOINT_GLOBALS)
    if not isinstance(payload, dict) or payload.get("format") != _CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a GA checkpoint")
    if payload.get("version") != _CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint version {payload.get('version')!r}, "
            f"expected {_CHECKPOINT_VERSION}"
        )
    try:
        stored: GAConfig = payload["config"]
        if payload["n_genes"] != n_genes:
            raise CheckpointError(
                f"checkpoint {path} is for {payload['n_genes']!r} genes, not {n_genes}"
            )
        differences = [
            f"{f.name} ({getattr(stored, f.name)!r} != {getattr(config, f.name)!r})"
            for f in dataclasses.fields(GAConfig)
            if f.name not in _RESUME_FREE_FIELDS
            and getattr(stored, f.name) != getattr(config, f.name)
        ]
        if differences:
            raise CheckpointError(
                f"checkpoint {path} was written with a different config: " + ", ".join(differences)
            )
        kind = getattr(np.random, str(payload["numpy_bit_generator"]), None)
        if not (isinstance(kind, type) and issubclass(kind, np.random.BitGenerator)):
            raise ValueError(f"unknown bit generator {payload['numpy_bit_generator']!r}")
        bit_generator = kind()
        bit_generator.state = payload["numpy_state"]
        genomes = np.array(payload["population"], dtype=float)
        evaluations = list(payload["evaluations"])
        if genomes.shape != (config.population, n_genes) or len(evaluations) != len(genomes):
            raise CheckpointError(f"checkpoint {path} holds a population of the wrong shape")
        state = _State(
            generation=int(payload["generation"]),
            genomes=genomes,
            evaluations=evaluations,
            best_genome=np.array(payload["best_genome"], dtype=float),
            best_evaluation=payload["best_evaluation"],
            stall=int(payload["stall"]),
            step=float(payload["mutation_step"]),
            random_state=payload["random_state"],
            np_rng=np.random.Generator(bit_generator),
            history=list(payload["history"]),
            total_evaluations=int(payload["total_evaluations"]),
        )
        _check_state(state, config, n_genes)
        return state
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"corrupt checkpoint {path}: {type(exc).__name__}: {exc}") from None


def _log_line(record: GenerationRecord) -> str:
    return json.dumps(record.to_json_dict(), sort_keys=True) + "\n"


def _append_log(path: Path, record: GenerationRecord) -> None:
    with open(path, "a", encoding="utf-8") as handle:
        handle.write(_log_line(record))
        handle.flush()
        os.fsync(handle.fileno())


def _save(run_dir: Path | None, state: _State, config: GAConfig, n_genes: int) -> None:
    """Checkpoint, then log: a kill in between is repaired on resume (log rewritten)."""
    if run_dir is None:
        return
    atomic_pickle(run_dir / CHECKPOINT_NAME, _checkpoint_payload(state, config, n_genes))
    _append_log(run_dir / LOG_NAME, state.history[-1])


def run_ga(
    config: GAConfig,
    n_genes: int,
    evaluate: EvaluateChunk,
    *,
    executor: Executor | None = None,
    run_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    initial_population: np.ndarray | None = None,
    on_generation: Callable[[GenerationRecord], None] | None = None,
) -> GAResult:
    """Minimise ``evaluate`` over genomes in [0, 1]^``n_genes`` with an elitist GA.

    Each generation: the ``config.n_elite`` best individuals survive unchanged with their
    cached evaluations; the rest are bred (see :class:`GAConfig`) and only they are evaluated,
    split into ``max(ceil(n_new / config.chunk_size), executor.n_workers)`` contiguous chunks
    passed to
    ``executor.map_chunks(evaluate, chunks)``. After a generation that improved the best
    fitness the mutation step is multiplied by ``step_increase``, otherwise by
    ``step_decrease``, within ``[min_step, max_step]``. The run stops after
    ``config.generations`` bred generations or ``config.stall_generations`` generations in a
    row without improvement.

    The result depends only on ``config``, ``n_genes``, ``initial_population`` and the values
    ``evaluate`` returns, not on the executor or chunking: breeding uses a private copy of
    Python's ``random`` state (swapped into the global module, which DEAP uses, only while
    breeding) and a ``numpy.random.Generator``, both seeded from ``config.seed``.

    With ``run_dir``, every generation (0 included) atomically rewrites
    ``run_dir/checkpoint.pkl`` (population, evaluations, best so far, stall counter, step,
    both RNG states, history, config) and appends one line to ``run_dir/log.jsonl``. A fresh
    run (``resume=False``) overwrites both.

    Args:
        config: GA settings.
        n_genes: Genome length G (>= 1; crossover needs G >= 2 and is skipped otherwise).
        evaluate: Evaluates a ``(K, G)`` chunk, returning K :class:`Evaluation` in order. It
            must be picklable for process/Ray executors and deterministic for reproducibility.
        executor: Where chunks are evaluated; default :class:`~testbed.executors.SerialExecutor`.
            It is not closed by this function.
        run_dir: Directory for the checkpoint and log (created if needed); ``None`` disables
            both.
        resume: Continue from ``run_dir/checkpoint.pkl``: the continuation is identical to an
            uninterrupted run. ``config`` may differ from the stored one only in
            ``generations`` and ``stall_generations``; ``log.jsonl`` is rewritten from the
            stored history; ``initial_population`` is ignored; ``on_generation`` is called
            only for new generations. If no checkpoint exists yet a fresh run starts, so the
            same call both starts and restarts a preemptible job.
        initial_population: Optional ``(k, G)`` genomes (k <= population, values in [0, 1])
            for generation 0; the remaining rows are drawn uniformly.
        on_generation: Called with each new :class:`GenerationRecord` after it was
            checkpointed (an exception raised here aborts the run; the checkpoint stays valid).

    Returns:
        The best genome, its evaluation, the history and why the run stopped.

    Raises:
        ValueError: Invalid arguments, or ``evaluate`` returned the wrong number of results.
        TypeError: ``evaluate`` returned something other than :class:`Evaluation` objects.
        CheckpointError: ``resume=True`` and the checkpoint is unreadable, corrupt, or was
            written for another config or genome length.
    """
    if isinstance(n_genes, bool) or not isinstance(n_genes, int | np.integer) or n_genes < 1:
        raise ValueError(f"n_genes must be a positive integer, got {n_genes!r}")
    n_genes = int(n_genes)
    executor = SerialExecutor() if executor is None else executor
    run_path = None if run_dir is None else Path(run_dir)
    if resume and run_path is None:
        raise ValueError("resume=True needs a run_dir")
    state: _State | None = None
    if run_path is not None:
        run_path.mkdir(parents=True, exist_ok=True)
        if resume and (run_path / CHECKPOINT_NAME).exists():
            state = _load_checkpoint(run_path / CHECKPOINT_NAME, config, n_genes)
            atomic_write_text(run_path / LOG_NAME, "".join(map(_log_line, state.history)))
    if state is None:
        started = time.perf_counter()
        np_rng = np.random.default_rng(config.seed)
        genomes = _initial_genomes(config, n_genes, initial_population, np_rng)
        evaluations = _evaluate(evaluate, genomes, executor, config.chunk_size)
        best = int(np.argmin([_rank_value(e) for e in evaluations]))
        state = _State(
            generation=0,
            genomes=genomes,
            evaluations=evaluations,
            best_genome=genomes[best].copy(),
            best_evaluation=evaluations[best],
            stall=0,
            step=config.mutation_step,
            random_state=random.Random(config.seed).getstate(),
            np_rng=np_rng,
            history=[],
            total_evaluations=len(genomes),
        )
        record = _record(state, len(genomes), time.perf_counter() - started, state.step)
        state.history.append(record)
        if run_path is not None:
            atomic_write_text(run_path / LOG_NAME, "")
        _save(run_path, state, config, n_genes)
        if on_generation is not None:
            on_generation(record)

    n_elite = config.n_elite
    while True:
        if state.generation >= config.generations:
            stopped_because = "generations"
            break
        if state.stall >= config.stall_generations:
            stopped_because = "stall"
            break
        started = time.perf_counter()
        step_used = state.step
        ranks = np.array([_rank_value(e) for e in state.evaluations])
        elites = np.argsort(ranks, kind="stable")[:n_elite]
        children = _breed_in_own_stream(state, config, config.population - n_elite)
        child_evaluations = _evaluate(evaluate, children, executor, config.chunk_size)
        state.genomes = np.vstack([state.genomes[elites], children])
        state.evaluations = [state.evaluations[i] for i in elites] + child_evaluations
        state.generation += 1
        state.total_evaluations += len(children)
        best = int(np.argmin([_rank_value(e) for e in state.evaluations]))
        if _improves(_rank_value(state.evaluations[best]), _rank_value(state.best_evaluation)):
            state.best_genome = state.genomes[best].copy()
            state.best_evaluation = state.evaluations[best]
            state.stall = 0
            state.step = min(config.max_step, state.step * config.step_increase)
        else:
            state.stall += 1
            state.step = max(config.min_step, state.step * config.step_decrease)
        record = _record(state, len(children), time.perf_counter() - started, step_used)
        state.history.append(record)
        _save(run_path, state, config, n_genes)
        if on_generation is not None:
            on_generation(record)

    return GAResult(
        best_genome=state.best_genome.copy(),
        best_evaluation=state.best_evaluation,
        history=tuple(state.history),
        stopped_because=stopped_because,
        generations_run=state.generation,
    )
