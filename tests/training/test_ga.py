"""Tests of the genetic algorithm, its mutation operator, checkpoints and resume."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from testbed._io import atomic_pickle, atomic_write_json, atomic_write_text, load_pickle
from testbed.errors import CheckpointError
from testbed.training.ga.checkpoint import CHECKPOINT_NAME, LOG_NAME
from testbed.training.ga.config import Evaluation, GAConfig, GAResult, GenerationRecord
from testbed.training.ga.loop import run_ga
from testbed.training.ga.operators import adaptive_feasible_mutation

G = 74


@dataclass(frozen=True)
class Sphere:
    """Squared distance to a target inside the box plus a small L1 penalty term."""

    n_genes: int = G

    def target(self) -> np.ndarray:
        return np.linspace(0.15, 0.85, self.n_genes)

    def __call__(self, chunk: np.ndarray) -> list[Evaluation]:
        assert chunk.ndim == 2 and chunk.shape[1] == self.n_genes
        assert np.all(chunk >= 0.0) and np.all(chunk <= 1.0), "genome left [0, 1]"
        diff = chunk - self.target()
        distance = np.sum(diff * diff, axis=1)
        penalty = 0.05 * np.mean(np.abs(diff), axis=1)
        return [
            Evaluation(fitness=float(d + p), terms={"distance": float(d), "penalty": float(p)})
            for d, p in zip(distance, penalty, strict=True)
        ]


class Kill(Exception):
    """Simulated crash."""


class ChunkRecordingExecutor:
    """Serial executor that splits into three chunks and records their sizes."""

    n_workers = 3

    def __init__(self) -> None:
        self.chunk_sizes: list[list[int]] = []

    def map_chunks(self, fn, chunks):
        chunks = list(chunks)
        self.chunk_sizes.append([len(c) for c in chunks])
        return [fn(c) for c in chunks]

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


SMALL = GAConfig(population=16, generations=12, stall_generations=50, seed=3, chunk_size=6)


def _fitnesses(result: GAResult) -> list[float]:
    return [r.best_fitness for r in result.history]


def test_improves_markedly_and_stays_in_bounds() -> None:
    config = GAConfig(population=32, generations=30, stall_generations=30, seed=0)
    records: list[GenerationRecord] = []
    result = run_ga(config, G, Sphere(), on_generation=records.append)  # Sphere asserts bounds
    initial = result.history[0].best_fitness
    assert result.best_evaluation.fitness < 0.5 * initial
    assert result.stopped_because == "generations"
    assert result.generations_run == 30
    assert len(result.history) == 31 and [r.generation for r in records] == list(range(31))
    assert result.best_genome.shape == (G,)
    assert np.all((result.best_genome >= 0) & (result.best_genome <= 1))
    terms = result.best_evaluation.terms
    assert set(terms) == {"distance", "penalty"}
    assert math.isclose(sum(terms.values()), result.best_evaluation.fitness, rel_tol=1e-12)
    assert result.best_evaluation == Sphere()(result.best_genome[None, :])[0]


def test_elitism_keeps_best_and_skips_re_evaluation() -> None:
    config = GAConfig(population=20, generations=15, stall_generations=50, seed=1, chunk_size=64)
    assert config.n_elite == 4
    calls: list[int] = []
    sphere = Sphere()

    def counting(chunk: np.ndarray) -> list[Evaluation]:
        calls.append(len(chunk))
        return sphere(chunk)

    result = run_ga(config, G, counting)
    best = _fitnesses(result)
    assert all(b <= a for a, b in zip(best, best[1:], strict=False))
    assert calls == [20] + [16] * 15
    assert [r.evaluations for r in result.history] == calls
    assert result.history[-1].total_evaluations == sum(calls)
    assert all(r.mean_fitness >= r.best_fitness for r in result.history)


def test_elite_count_rounding() -> None:
    assert GAConfig().n_elite == 13  # ceil(0.2 * 64 = 12.8)
    assert GAConfig(population=10, elite_ratio=0.2).n_elite == 2
    assert GAConfig(population=30, elite_ratio=0.1).n_elite == 3  # 3.0000000000000004
    assert GAConfig(population=10, elite_ratio=0.01).n_elite == 1
    assert GAConfig(population=10, elite_ratio=0.0).n_elite == 0
    assert GAConfig(population=4, elite_ratio=0.99).n_elite == 3


@pytest.mark.parametrize(
    "kwargs",
    [
        {"population": 1},
        {"elite_ratio": 1.0},
        {"crossover_prob": 1.5},
        {"mutation_step": 0.0},
        {"min_step": 0.3},
        {"stall_generations": 0},
        {"step_decrease": 1.5},
        {"seed": -1},
    ],
)
def test_config_validation(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="GAConfig"):
        GAConfig(**kwargs)


def test_stall_rule_stops_on_constant_fitness() -> None:
    def constant(chunk: np.ndarray) -> list[Evaluation]:
        return [Evaluation.from_terms({"distance": 1.0, "penalty": 0.5}) for _ in chunk]

    config = GAConfig(population=10, generations=100, stall_generations=5, seed=0)
    result = run_ga(config, 6, constant)
    assert result.stopped_because == "stall"
    assert result.generations_run == 5
    assert [r.stall for r in result.history] == [0, 1, 2, 3, 4, 5]
    steps = [r.mutation_step for r in result.history]
    assert steps == [0.1, 0.1, 0.05, 0.025, 0.0125, 0.00625]


def test_same_seed_same_result_regardless_of_chunking_and_global_random() -> None:
    first = run_ga(SMALL, G, Sphere())
    executor = ChunkRecordingExecutor()

    def noisy_callback(record: GenerationRecord) -> None:
        random.random()  # the caller's random stream must not affect the GA

    random.seed(12345)
    second = run_ga(SMALL, G, Sphere(), executor=executor, on_generation=noisy_callback)
    assert np.array_equal(first.best_genome, second.best_genome)
    assert first.best_evaluation == second.best_evaluation
    assert _fitnesses(first) == _fitnesses(second)
    assert executor.chunk_sizes[0] == [6, 5, 5]
    assert executor.chunk_sizes[1] == [4, 4, 4]  # 12 new (16 - ceil(3.2) elites), 3 workers


def test_different_seeds_differ() -> None:
    a = run_ga(SMALL, G, Sphere())
    b = run_ga(dataclasses.replace(SMALL, seed=4), G, Sphere())
    assert not np.array_equal(a.best_genome, b.best_genome)
    assert _fitnesses(a) != _fitnesses(b)


def test_initial_population_is_used() -> None:
    seeds = np.tile(Sphere().target(), (2, 1))
    config = GAConfig(population=8, generations=0, seed=0)
    result = run_ga(config, G, Sphere(), initial_population=seeds)
    assert result.best_evaluation.terms["distance"] == 0.0
    assert result.stopped_because == "generations" and result.generations_run == 0
    with pytest.raises(ValueError, match="initial_population"):
        run_ga(config, G, Sphere(), initial_population=seeds + 1.0)


def _read_log(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / LOG_NAME).read_text().splitlines()]


@pytest.mark.parametrize("where", ["callback", "evaluate"])
def test_kill_and_resume_matches_uninterrupted_run(tmp_path: Path, where: str) -> None:
    reference = run_ga(SMALL, G, Sphere(), run_dir=tmp_path / "reference")
    run_dir = tmp_path / "interrupted"
    sphere = Sphere()
    calls = {"evaluate": 0}

    def dying_evaluate(chunk: np.ndarray) -> list[Evaluation]:
        calls["evaluate"] += 1
        if where == "evaluate" and calls["evaluate"] == 12:  # gen 0: 3 chunks, then 2 each: gen 5
            raise Kill
        return sphere(chunk)

    def dying_callback(record: GenerationRecord) -> None:
        if where == "callback" and record.generation == 5:
            raise Kill

    with pytest.raises(Kill):
        run_ga(SMALL, G, dying_evaluate, run_dir=run_dir, on_generation=dying_callback)
    assert len(_read_log(run_dir)) == (6 if where == "callback" else 5)

    seen: list[int] = []
    resumed = run_ga(
        SMALL,
        G,
        sphere,
        run_dir=run_dir,
        resume=True,
        on_generation=lambda r: seen.append(r.generation),
    )
    assert seen == list(range(6 if where == "callback" else 5, 13))
    assert np.array_equal(resumed.best_genome, reference.best_genome)
    assert resumed.best_evaluation == reference.best_evaluation
    assert _fitnesses(resumed) == _fitnesses(reference)
    assert resumed.stopped_because == reference.stopped_because
    log = _read_log(run_dir)
    assert [line["generation"] for line in log] == list(range(13))
    assert [line["best_fitness"] for line in log] == _fitnesses(reference)
    assert sorted(p.name for p in run_dir.iterdir()) == [CHECKPOINT_NAME, LOG_NAME]

    # Resuming a finished run returns the same result and leaves the log alone.
    again = run_ga(SMALL, G, sphere, run_dir=run_dir, resume=True)
    assert np.array_equal(again.best_genome, reference.best_genome)
    assert len(_read_log(run_dir)) == 13
    # A resume may extend the run (generations is not part of the trajectory).
    longer = run_ga(
        dataclasses.replace(SMALL, generations=14), G, sphere, run_dir=run_dir, resume=True
    )
    assert longer.generations_run == 14 and len(_read_log(run_dir)) == 15


def test_checkpoint_contents(tmp_path: Path) -> None:
    result = run_ga(SMALL, G, Sphere(), run_dir=tmp_path)
    payload = load_pickle(tmp_path / CHECKPOINT_NAME)
    assert payload["generation"] == 12
    assert payload["population"].shape == (16, G)
    assert len(payload["evaluations"]) == 16
    assert np.array_equal(payload["best_genome"], result.best_genome)
    assert payload["config"] == SMALL
    assert payload["history"] == result.history
    for key in ("stall", "mutation_step", "random_state", "numpy_state"):
        assert key in payload
    log = _read_log(tmp_path)
    assert [line["generation"] for line in log] == list(range(13))
    assert {"best_fitness", "mean_fitness", "best_terms", "evals_per_s", "wall_s"} <= set(log[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT_NAME, LOG_NAME]


def test_resume_without_checkpoint_starts_fresh(tmp_path: Path) -> None:
    result = run_ga(SMALL, G, Sphere(), run_dir=tmp_path / "new", resume=True)
    assert np.array_equal(result.best_genome, run_ga(SMALL, G, Sphere()).best_genome)
    with pytest.raises(ValueError, match="run_dir"):
        run_ga(SMALL, G, Sphere(), resume=True)


def test_resume_with_mismatched_config_or_corrupt_checkpoint(tmp_path: Path) -> None:
    short = dataclasses.replace(SMALL, generations=2)
    run_ga(short, G, Sphere(), run_dir=tmp_path)
    with pytest.raises(CheckpointError, match="population"):
        run_ga(
            dataclasses.replace(short, population=18), G, Sphere(), run_dir=tmp_path, resume=True
        )
    with pytest.raises(CheckpointError, match="seed"):
        run_ga(dataclasses.replace(short, seed=9), G, Sphere(), run_dir=tmp_path, resume=True)
    with pytest.raises(CheckpointError, match="genes"):
        run_ga(short, G - 1, Sphere(G - 1), run_dir=tmp_path, resume=True)
    (tmp_path / CHECKPOINT_NAME).write_bytes(b"\x80\x05garbage")
    with pytest.raises(CheckpointError, match="corrupt"):
        run_ga(short, G, Sphere(), run_dir=tmp_path, resume=True)
    atomic_pickle(tmp_path / CHECKPOINT_NAME, {"something": "else"})
    with pytest.raises(CheckpointError, match="not a GA checkpoint"):
        run_ga(short, G, Sphere(), run_dir=tmp_path, resume=True)


def test_atomic_writes_leave_no_temp_files(tmp_path: Path) -> None:
    target = tmp_path / "data.json"
    atomic_write_json(target, {"b": 1, "a": [1, 2]})
    assert target.read_text() == '{\n  "a": [\n    1,\n    2\n  ],\n  "b": 1\n}\n'
    atomic_write_text(tmp_path / "note.txt", "hello")
    assert (tmp_path / "note.txt").read_text() == "hello"
    atomic_pickle(tmp_path / "obj.pkl", {"x": np.arange(3)})
    assert np.array_equal(load_pickle(tmp_path / "obj.pkl")["x"], np.arange(3))
    with pytest.raises(TypeError):
        atomic_write_json(target, {"bad": object()})
    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        atomic_pickle(tmp_path / "obj.pkl", {"bad": lambda: None})
    assert json.loads(target.read_text()) == {"a": [1, 2], "b": 1}  # old contents intact
    assert load_pickle(tmp_path / "obj.pkl")["x"].tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.json", "note.txt", "obj.pkl"]
    with pytest.raises(CheckpointError, match="not found"):
        load_pickle(tmp_path / "missing.pkl")


@settings(max_examples=300, deadline=None)
@given(
    parent=st.integers(1, 40).flatmap(
        lambda n: hnp.arrays(
            np.float64,
            n,
            elements=st.one_of(
                st.sampled_from([0.0, 1.0, 0.5, 1e-300, 1.0 - 2**-53]),
                st.floats(0.0, 1.0, allow_nan=False),
            ),
        )
    ),
    step=st.one_of(st.just(0.0), st.floats(1e-9, 100.0)),
    seed=st.integers(0, 2**32 - 1),
)
def test_mutation_stays_feasible(parent: np.ndarray, step: float, seed: int) -> None:
    original = parent.copy()
    child = adaptive_feasible_mutation(parent, step, np.random.default_rng(seed))
    assert np.array_equal(parent, original)
    assert child.shape == parent.shape
    assert np.all(child >= 0.0) and np.all(child <= 1.0)
    rms = math.sqrt(float(np.mean((child - parent) ** 2)))
    assert rms <= step * (1 + 1e-9) + 1e-15
    if step == 0.0:
        assert np.array_equal(child, parent)
    elif step >= 1e-6:
        assert not np.array_equal(child, parent)  # never stuck, even on the bounds


def test_mutation_full_step_inside_box() -> None:
    rng = np.random.default_rng(0)
    parent = np.full(G, 0.5)
    child = adaptive_feasible_mutation(parent, 0.05, rng)
    assert math.isclose(math.sqrt(float(np.mean((child - parent) ** 2))), 0.05, rel_tol=1e-9)
    corner = np.zeros(G)
    child = adaptive_feasible_mutation(corner, 0.05, rng)
    assert np.all(child > 0.0)  # every gene moved inward from the lower bound
    with pytest.raises(ValueError):
        adaptive_feasible_mutation(np.array([1.5]), 0.1, rng)


def test_evaluate_contract_errors() -> None:
    config = GAConfig(population=4, generations=1)
    with pytest.raises(ValueError, match="evaluations for a chunk"):
        run_ga(config, 3, lambda chunk: [Evaluation(0.0)])
    with pytest.raises(TypeError, match="Evaluation"):
        run_ga(config, 3, lambda chunk: [0.0] * len(chunk))


def test_nan_fitness_ranks_worst() -> None:
    def half_nan(chunk: np.ndarray) -> list[Evaluation]:
        return [Evaluation(math.nan if x[0] > 0.5 else float(x.sum())) for x in chunk]

    result = run_ga(GAConfig(population=12, generations=5, seed=2), 4, half_nan)
    assert math.isfinite(result.best_evaluation.fitness)
    assert result.best_genome[0] <= 0.5
