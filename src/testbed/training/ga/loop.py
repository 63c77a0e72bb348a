"""The elitist GA's generation loop (see `run_ga`).

The result depends only on the config, the genome length, the initial population and the
values ``evaluate`` returns, not on the executor or the chunking: breeding uses a private copy
of Python's ``random`` state (swapped into the global module, which DEAP uses, only while
breeding) and a ``numpy.random.Generator``, both seeded from ``config.seed``. With a run
directory, every generation (0 included) atomically rewrites ``checkpoint.pkl`` (population,
evaluations, best so far, stall counter, step, both RNG states, history, config) and appends
one line to ``log.jsonl``; a fresh run overwrites both.
"""

from __future__ import annotations

import math
import os
import random
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from testbed._io import atomic_write_text
from testbed.training.executors import Executor, SerialExecutor
from testbed.training.ga.checkpoint import (
    CHECKPOINT_NAME,
    LOG_NAME,
    load_checkpoint,
    log_line,
    save,
)
from testbed.training.ga.config import (
    EvaluateChunk,
    Evaluation,
    GAConfig,
    GAResult,
    GAState,
    GenerationRecord,
)
from testbed.training.ga.operators import breed_in_own_stream, rank_value

IMPROVEMENT_RTOL = 1e-12
"""A new best must satisfy ``new < best - IMPROVEMENT_RTOL * abs(best)`` to count as improvement."""


def _improves(new: float, best: float) -> bool:
    if not math.isfinite(best):
        return new < best
    return new < best - IMPROVEMENT_RTOL * abs(best)


# mj_step seconds of every genome evaluated in this process's GA runs, wherever the episodes
# ran (the evaluations carry them back from worker processes and Ray tasks)
PHYSICS_SEEN = {"seconds": 0.0}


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
    PHYSICS_SEEN["seconds"] += math.fsum(e.physics_s for e in flat)
    return flat


def _record(state: GAState, n_evaluated: int, wall_s: float, step_used: float) -> GenerationRecord:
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

    The result depends only on the inputs and the values ``evaluate`` returns (see the
    module docstring); with ``run_dir`` every generation is checkpointed.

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
    state: GAState | None = None
    if run_path is not None:
        run_path.mkdir(parents=True, exist_ok=True)
        if resume and (run_path / CHECKPOINT_NAME).exists():
            state = load_checkpoint(run_path / CHECKPOINT_NAME, config, n_genes)
            atomic_write_text(run_path / LOG_NAME, "".join(map(log_line, state.history)))
    if state is None:
        state = _first_generation(config, n_genes, evaluate, executor, initial_population)
        if run_path is not None:
            atomic_write_text(run_path / LOG_NAME, "")
        save(run_path, state, config, n_genes)
        if on_generation is not None:
            on_generation(state.history[-1])
    while True:
        if state.generation >= config.generations:
            stopped_because = "generations"
            break
        if state.stall >= config.stall_generations:
            stopped_because = "stall"
            break
        _next_generation(state, config, evaluate, executor)
        save(run_path, state, config, n_genes)
        if on_generation is not None:
            on_generation(state.history[-1])
    return GAResult(
        best_genome=state.best_genome.copy(),
        best_evaluation=state.best_evaluation,
        history=tuple(state.history),
        stopped_because=stopped_because,
        generations_run=state.generation,
        population=state.genomes.copy(),
    )


def _first_generation(config: GAConfig, n_genes: int, evaluate: EvaluateChunk,
                      executor: Executor, initial: np.ndarray | None) -> GAState:
    """Generation 0: the initial population, evaluated."""
    started = time.perf_counter()
    np_rng = np.random.default_rng(config.seed)
    genomes = _initial_genomes(config, n_genes, initial, np_rng)
    evaluations = _evaluate(evaluate, genomes, executor, config.chunk_size)
    best = int(np.argmin([rank_value(e) for e in evaluations]))
    state = GAState(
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
    state.history.append(_record(state, len(genomes), time.perf_counter() - started,
                                 state.step))
    return state


def _next_generation(state: GAState, config: GAConfig, evaluate: EvaluateChunk,
                     executor: Executor) -> None:
    """Keep the elites, breed and evaluate the rest, adapt the step, record (in place)."""
    started = time.perf_counter()
    step_used = state.step
    n_elite = config.n_elite
    ranks = np.array([rank_value(e) for e in state.evaluations])
    elites = np.argsort(ranks, kind="stable")[:n_elite]
    children = breed_in_own_stream(state, config, config.population - n_elite)
    child_evaluations = _evaluate(evaluate, children, executor, config.chunk_size)
    state.genomes = np.vstack([state.genomes[elites], children])
    state.evaluations = [state.evaluations[i] for i in elites] + child_evaluations
    state.generation += 1
    state.total_evaluations += len(children)
    best = int(np.argmin([rank_value(e) for e in state.evaluations]))
    if _improves(rank_value(state.evaluations[best]), rank_value(state.best_evaluation)):
        state.best_genome = state.genomes[best].copy()
        state.best_evaluation = state.evaluations[best]
        state.stall = 0
        state.step = min(config.max_step, state.step * config.step_increase)
    else:
        state.stall += 1
        state.step = max(config.min_step, state.step * config.step_decrease)
    state.history.append(_record(state, len(children), time.perf_counter() - started,
                                 step_used))
