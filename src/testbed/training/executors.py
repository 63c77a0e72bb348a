"""Swappable chunk executors (serial, process pool, Ray) that map a function over work chunks."""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from types import TracebackType
from typing import Any, Protocol, Self, runtime_checkable

from testbed.errors import ExecutorError

__all__ = [
    "EXECUTOR_NAMES",
    "Executor",
    "ExecutorError",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "as_finished",
    "default_n_workers",
    "make_executor",
]

EXECUTOR_NAMES: tuple[str, ...] = ("serial", "process", "ray")
"""Names accepted by :func:`make_executor`."""

RAY_INSTALL_HINT = "pip install 'testbed[ray]'"


@runtime_checkable
class Executor(Protocol):
    """What the GA needs from an executor.

    ``map_chunks(fn, chunks)`` returns ``[fn(c) for c in chunks]`` in order, possibly computing
    the calls in parallel; ``n_workers`` is how many chunks are worth making per call. The
    shipped executors also have ``iter_chunks(fn, chunks)``, which yields ``(index, result)``
    as each call finishes (see :func:`as_finished`, which falls back to ``map_chunks``).
    """

    @property
    def n_workers(self) -> int:
        """Number of chunks the executor can work on at once."""
        ...

    def map_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> list[Any]:
        """Apply ``fn`` to every chunk and return the results in chunk order."""
        ...

    def close(self) -> None:
        """Release workers; the executor must not be used afterwards."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


def default_n_workers() -> int:
    """Number of CPUs this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _check_n_workers(n_workers: int | None) -> int:
    if n_workers is None:
        return default_n_workers()
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"n_workers must be a positive integer or None, got {n_workers!r}")
    return n_workers


class _ContextManagerMixin:
    """``with`` support: ``close()`` on exit."""

    def close(self) -> None:
        """Release resources (no-op by default)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class SerialExecutor(_ContextManagerMixin):
    """Run every chunk in the calling process, one after the other."""

    n_workers: int = 1

    def map_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> list[Any]:
        """Return ``[fn(c) for c in chunks]``.

        Args:
            fn: Function applied to each chunk.
            chunks: The chunks.

        Returns:
            The results, in chunk order.
        """
        return [fn(chunk) for chunk in chunks]

    def iter_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]
                    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, fn(chunk))`` for every chunk, in chunk order."""
        for i, chunk in enumerate(chunks):
            yield i, fn(chunk)

    def __repr__(self) -> str:
        return "SerialExecutor()"


class ProcessExecutor(_ContextManagerMixin):
    """Run chunks in a local :class:`concurrent.futures.ProcessPoolExecutor`.

    The pool is started on the first :meth:`map_chunks` call and kept until :meth:`close`, so
    per-process start-up (imports, module-level caches) is paid once per run, not per call.
    ``fn`` and the chunks are pickled for every call: ``fn`` must be a top-level function, a
    :func:`functools.partial` of one, or an instance of a top-level picklable class.

    Args:
        n_workers: Number of worker processes; ``None`` means one per available CPU.
        mp_context: Multiprocessing start method. ``"spawn"`` (default) is the safe choice with
            threaded native libraries (MuJoCo, OpenGL, BLAS); ``"forkserver"`` starts workers
            faster on POSIX; ``"fork"`` is accepted but not recommended.
    """

    def __init__(self, n_workers: int | None = None, mp_context: str = "spawn") -> None:
        self._n_workers = _check_n_workers(n_workers)
        methods = multiprocessing.get_all_start_methods()
        if mp_context not in methods:
            raise ValueError(
                f"mp_context must be one of {', '.join(methods)} on this platform, "
                f"got {mp_context!r}"
            )
        self._mp_context = mp_context
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._closed = False

    @property
    def n_workers(self) -> int:
        """Number of worker processes."""
        return self._n_workers

    @property
    def mp_context(self) -> str:
        """The multiprocessing start method."""
        return self._mp_context

    def _get_pool(self) -> concurrent.futures.ProcessPoolExecutor:
        if self._closed:
            raise ExecutorError("ProcessExecutor is closed")
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self._n_workers,
                mp_context=multiprocessing.get_context(self._mp_context),
                initializer=_ignore_sigint,
            )
        return self._pool

    def map_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> list[Any]:
        """Apply ``fn`` to every chunk in the worker processes.

        Args:
            fn: Picklable function applied to each chunk.
            chunks: Picklable chunks.

        Returns:
            The results, in chunk order.

        Raises:
            ExecutorError: The executor was closed.
            Exception: Whatever ``fn`` raised in a worker (re-raised here).
        """
        chunks = list(chunks)
        if not chunks:
            return []
        return list(self._get_pool().map(fn, chunks))

    def iter_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]
                    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, fn(chunk))`` as each worker finishes a chunk; a free worker takes
        the next chunk at once, so one long chunk holds up no other. Chunks not yet started
        are cancelled when the caller stops early or ``fn`` raises. Raises as
        :meth:`map_chunks` does."""
        futures: dict[concurrent.futures.Future[Any], int] = {}
        pool = self._get_pool()
        try:
            for i, chunk in enumerate(chunks):
                futures[pool.submit(fn, chunk)] = i
            for done in concurrent.futures.as_completed(futures):
                yield futures[done], done.result()
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        """Shut the worker processes down (waits for running calls)."""
        self._closed = True
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __repr__(self) -> str:
        return f"ProcessExecutor(n_workers={self._n_workers}, mp_context={self._mp_context!r})"


def _ignore_sigint() -> None:
    """Worker start-up: Ctrl-C is the parent's to handle (it shuts the pool down), so the
    workers do not print a traceback each."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _apply_chunk(fn: Callable[[Any], Any], chunk: Any) -> Any:
    """Ray task body: ``fn(chunk)`` (top-level so workers import it from the installed package)."""
    return fn(chunk)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ExecutorError(
            f"the 'ray' executor needs the optional ray package ({exc}); "
            f"install it with: {RAY_INSTALL_HINT}"
        ) from None
    return ray


class RayExecutor(_ContextManagerMixin):
    """Run chunks as Ray tasks, locally or on an existing Ray cluster.

    Ray is imported when the executor is created. If Ray is not initialised yet, it is started
    here: locally with ``num_cpus=n_workers`` (``address=None``) or by connecting to
    ``address`` (e.g. ``"auto"`` or ``"ray://host:10001"``); the dashboard is disabled and worker
    logs are not forwarded. :meth:`close` shuts Ray down only if this executor started it.
    Each task reserves one CPU. ``fn`` is put into the object store once per :meth:`map_chunks`
    call; it must be picklable by cloudpickle and its module importable on the workers (true
    for code in the installed ``testbed`` package).

    Args:
        n_workers: Number of chunks per call; ``None`` means the number of CPUs Ray reports
            for the cluster.
        address: Address of an existing Ray cluster; ``None`` starts a local one.

    Raises:
        ExecutorError: Ray is not installed (the message says how to install it).
    """

    def __init__(self, n_workers: int | None = None, address: str | None = None) -> None:
        if n_workers is not None:
            _check_n_workers(n_workers)
        ray = _import_ray()
        self._ray = ray
        self._owns_ray = False
        if not ray.is_initialized():
            init_kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
            }
            if address is None:
                init_kwargs["num_cpus"] = n_workers
            else:
                init_kwargs["address"] = address
            ray.init(**init_kwargs)
            self._owns_ray = True
        if n_workers is None:
            n_workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._n_workers = n_workers
        self._remote = ray.remote(num_cpus=1)(_apply_chunk)
        self._closed = False

    @property
    def n_workers(self) -> int:
        """Number of chunks worth making per call."""
        return self._n_workers

    @property
    def owns_ray(self) -> bool:
        """Whether this executor initialised Ray (and will shut it down on close)."""
        return self._owns_ray

    def map_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> list[Any]:
        """Apply ``fn`` to every chunk as Ray tasks.

        Args:
            fn: Function applied to each chunk (cloudpickled once per call).
            chunks: The chunks.

        Returns:
            The results, in chunk order.

        Raises:
            ExecutorError: The executor was closed.
            Exception: Whatever ``fn`` raised in a task (as Ray re-raises it).
        """
        if self._closed:
            raise ExecutorError("RayExecutor is closed")
        chunks = list(chunks)
        if not chunks:
            return []
        fn_ref = self._ray.put(fn)
        refs = [self._remote.remote(fn_ref, chunk) for chunk in chunks]
        return list(self._ray.get(refs))

    def iter_chunks(self, fn: Callable[[Any], Any], chunks: Iterable[Any]
                    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, fn(chunk))`` as each task finishes (``ray.wait``); tasks not yet
        finished are cancelled when the caller stops early or a task raises. Raises as
        :meth:`map_chunks` does."""
        if self._closed:
            raise ExecutorError("RayExecutor is closed")
        chunks = list(chunks)
        if not chunks:
            return
        fn_ref = self._ray.put(fn)
        index = {ref: i for i, ref in enumerate(self._remote.remote(fn_ref, c) for c in chunks)}
        pending = list(index)
        try:
            while pending:
                ready, pending = self._ray.wait(pending, num_returns=1)
                yield index[ready[0]], self._ray.get(ready[0])
        finally:
            for ref in pending:
                self._ray.cancel(ref)

    def close(self) -> None:
        """Shut Ray down if this executor started it."""
        if self._closed:
            return
        self._closed = True
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()

    def __repr__(self) -> str:
        return f"RayExecutor(n_workers={self._n_workers}, owns_ray={self._owns_ray})"


def as_finished(executor: Executor, fn: Callable[[Any], Any], chunks: Iterable[Any]
                ) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(chunk))`` for every chunk as its call finishes, in any order.

    An executor with ``iter_chunks`` (every shipped one) streams; one with only
    ``map_chunks`` runs the chunks in waves of ``n_workers``, each yielded in order once its
    wave is done.
    """
    stream = getattr(executor, "iter_chunks", None)
    if stream is not None:
        yield from stream(fn, chunks)
        return
    chunks = list(chunks)
    per_call = max(1, getattr(executor, "n_workers", 1))
    for start in range(0, len(chunks), per_call):
        results = executor.map_chunks(fn, chunks[start:start + per_call])
        yield from enumerate(results, start)


def make_executor(name: str, n_workers: int | None = None) -> Executor:
    """Create an executor by name.

    Args:
        name: ``"serial"``, ``"process"`` or ``"ray"`` (case-insensitive).
        n_workers: Worker count for ``"process"`` and ``"ray"`` (``None``: one per CPU);
            ignored by ``"serial"``.

    Returns:
        A new executor; close it (or use it as a context manager) when done.

    Raises:
        ValueError: Unknown name (the message lists the valid ones).
        ExecutorError: ``"ray"`` was requested but Ray is not installed.
    """
    key = name.strip().lower() if isinstance(name, str) else name
    if key == "serial":
        return SerialExecutor()
    if key == "process":
        return ProcessExecutor(n_workers=n_workers)
    if key == "ray":
        return RayExecutor(n_workers=n_workers)
    raise ValueError(f"unknown executor {name!r}; valid choices: {', '.join(EXECUTOR_NAMES)}")
