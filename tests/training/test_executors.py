"""Tests of the serial, process and Ray chunk executors."""

from __future__ import annotations

import functools
import importlib.util
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from testbed.errors import ExecutorError
from testbed.training.executors import (
    EXECUTOR_NAMES,
    Executor,
    ProcessExecutor,
    RayExecutor,
    SerialExecutor,
    as_finished,
    make_executor,
)
from testbed.training.ga.config import Evaluation, GAConfig, GAResult
from testbed.training.ga.loop import run_ga

N_GENES = 8
CONFIG = GAConfig(population=12, generations=6, stall_generations=50, seed=7)
HAVE_RAY = importlib.util.find_spec("ray") is not None


@dataclass(frozen=True)
class Sphere:
    """Picklable chunk fitness: squared distance to a point plus an L1 penalty."""

    centre: float = 0.3

    def __call__(self, chunk: np.ndarray) -> list[Evaluation]:
        diff = np.asarray(chunk) - self.centre
        return [
            Evaluation.from_terms(
                {"distance": float(np.sum(d * d)), "penalty": 0.1 * float(np.mean(np.abs(d)))}
            )
            for d in diff
        ]


def scaled_sum(chunk: np.ndarray, factor: float) -> list[float]:
    return [factor * float(row.sum()) for row in chunk]


def fail(chunk: np.ndarray) -> list[float]:
    raise ZeroDivisionError("boom")


def held(chunk: tuple[int, str]) -> int:
    """Chunk 0 waits for the last chunk's flag file (30 s at most), which the last one writes:
    it ends only if the other chunks run while it is held."""
    index, flag = chunk
    if index == 0:
        deadline = time.monotonic() + 30.0
        while not Path(flag).exists():
            if time.monotonic() > deadline:
                raise TimeoutError("the held chunk waited for the others in vain")
            time.sleep(0.01)
    if index == 3:
        Path(flag).touch()
    return 10 * index


class OnlyMaps:
    """An executor with ``map_chunks`` alone (a third party's), counting its calls."""

    n_workers = 2

    def __init__(self) -> None:
        self.calls: list[int] = []

    def map_chunks(self, fn, chunks):  # noqa: ANN001, ANN201
        chunks = list(chunks)
        self.calls.append(len(chunks))
        return [fn(c) for c in chunks]


def _chunks() -> list[np.ndarray]:
    return [np.full((k, 3), float(k)) for k in (1, 2, 3, 4, 5)]


def _expected() -> list[list[float]]:
    return [scaled_sum(c, 2.0) for c in _chunks()]


@pytest.fixture(scope="module")
def serial_result() -> GAResult:
    return run_ga(CONFIG, N_GENES, Sphere())


@pytest.fixture(scope="module")
def process_executor() -> Iterator[ProcessExecutor]:
    with ProcessExecutor(n_workers=2) as executor:
        yield executor


@pytest.fixture(scope="session")
def ray_executor() -> Iterator[RayExecutor]:
    if not HAVE_RAY:
        pytest.skip("ray is not installed (pip install 'testbed[ray]')")
    import ray.cloudpickle

    # Ray workers cannot import this test module, so ship its functions by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    executor = RayExecutor(n_workers=2)
    try:
        yield executor
    finally:
        executor.close()
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def _assert_same(a: GAResult, b: GAResult) -> None:
    assert np.array_equal(a.best_genome, b.best_genome)
    assert a.best_evaluation == b.best_evaluation
    assert [r.best_fitness for r in a.history] == [r.best_fitness for r in b.history]


def test_serial_executor() -> None:
    executor = SerialExecutor()
    assert isinstance(executor, Executor)
    assert executor.n_workers == 1
    assert executor.map_chunks(functools.partial(scaled_sum, factor=2.0), _chunks()) == _expected()
    assert executor.map_chunks(len, []) == []
    with executor:
        pass
    fn = functools.partial(scaled_sum, factor=2.0)
    assert list(executor.iter_chunks(fn, _chunks())) == list(enumerate(_expected()))


def test_as_finished_falls_back_to_waves_of_map_chunks() -> None:
    executor = OnlyMaps()
    fn = functools.partial(scaled_sum, factor=2.0)
    assert list(as_finished(executor, fn, _chunks())) == list(enumerate(_expected()))
    assert executor.calls == [2, 2, 1]  # five chunks in waves of n_workers
    assert list(as_finished(executor, fn, [])) == []


def test_process_executor_streams_past_a_held_chunk(process_executor: ProcessExecutor,
                                                    tmp_path: Path) -> None:
    """Chunk 0 holds its worker until chunk 3 is done: in waves of two workers it would wait
    for ever; streamed, the other worker takes chunks 1, 2 and 3 while it waits."""
    flag = str(tmp_path / "flag")
    got = list(as_finished(process_executor, held, [(i, flag) for i in range(4)]))
    assert sorted(got) == [(0, 0), (1, 10), (2, 20), (3, 30)]
    order = [i for i, _ in got]  # chunk 3 may be reported after chunk 0, but 1 and 2 not
    assert order.index(0) > max(order.index(1), order.index(2))
    with pytest.raises(ZeroDivisionError, match="boom"):
        list(process_executor.iter_chunks(fail, _chunks()))
    assert list(process_executor.iter_chunks(len, [])) == []


def test_process_executor_preserves_order(process_executor: ProcessExecutor) -> None:
    assert isinstance(process_executor, Executor)
    assert process_executor.n_workers == 2
    fn = functools.partial(scaled_sum, factor=2.0)
    assert process_executor.map_chunks(fn, _chunks()) == _expected()
    assert process_executor.map_chunks(fn, []) == []
    with pytest.raises(ZeroDivisionError, match="boom"):
        process_executor.map_chunks(fail, _chunks())


def test_process_executor_same_ga_result(
    process_executor: ProcessExecutor, serial_result: GAResult
) -> None:
    _assert_same(run_ga(CONFIG, N_GENES, Sphere(), executor=process_executor), serial_result)


def test_process_executor_validation_and_close() -> None:
    with pytest.raises(ValueError, match="mp_context"):
        ProcessExecutor(mp_context="teleport")
    with pytest.raises(ValueError, match="n_workers"):
        ProcessExecutor(n_workers=0)
    executor = ProcessExecutor(n_workers=1)
    executor.close()
    with pytest.raises(ExecutorError, match="closed"):
        executor.map_chunks(len, [[1]])
    with pytest.raises(ExecutorError, match="closed"):
        list(executor.iter_chunks(len, [[1]]))


def test_make_executor() -> None:
    assert EXECUTOR_NAMES == ("serial", "process", "ray")
    assert isinstance(make_executor("serial"), SerialExecutor)
    with make_executor("Process", n_workers=3) as executor:
        assert isinstance(executor, ProcessExecutor) and executor.n_workers == 3
    with pytest.raises(ValueError, match="serial, process, ray"):
        make_executor("dask")


def test_ray_missing_gives_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    with pytest.raises(ExecutorError, match=r"pip install 'testbed\[ray\]'"):
        RayExecutor()
    with pytest.raises(ExecutorError, match="testbed"):
        make_executor("ray")


@pytest.mark.ray
def test_ray_executor_preserves_order(ray_executor: RayExecutor) -> None:
    assert isinstance(ray_executor, Executor)
    assert ray_executor.n_workers == 2
    fn = functools.partial(scaled_sum, factor=2.0)
    assert ray_executor.map_chunks(fn, _chunks()) == _expected()
    assert ray_executor.map_chunks(fn, []) == []
    with pytest.raises(ZeroDivisionError, match="boom"):
        ray_executor.map_chunks(fail, _chunks())
    assert sorted(ray_executor.iter_chunks(fn, _chunks())) == list(enumerate(_expected()))
    with pytest.raises(ZeroDivisionError, match="boom"):
        list(ray_executor.iter_chunks(fail, _chunks()))


@pytest.mark.ray
def test_ray_executor_same_ga_result(ray_executor: RayExecutor, serial_result: GAResult) -> None:
    _assert_same(run_ga(CONFIG, N_GENES, Sphere(), executor=ray_executor), serial_result)
