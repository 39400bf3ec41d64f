"""Execution engines: run a `SampleTask` over chunks of samples on local processes or a Ray cluster.

Both engines split each chunk into one contiguous slice per worker, evaluate the slices in
parallel, and yield each chunk's columns in sample order, so the dataset is the same whatever the
engine or the number of workers. At most ``prefetch`` chunks are in flight at a time.

* ``local``: a `concurrent.futures.ProcessPoolExecutor` (``spawn`` start method) with one process
  per core by default; ``workers=1`` evaluates in this process.
* ``ray``: the same slices as Ray tasks, on the cluster at ``address`` (``ray start --head`` makes
  one; ``auto`` finds a running one) or, with no address, on a local Ray instance started with
  ``ray.init(num_cpus=workers)`` and shut down afterwards. Workers must be able to import
  tracktrav (the same environment on every node) and the module of a callable evaluator, unless
  that module is sent by value (``ray.cloudpickle.register_pickle_by_value(module)``).
"""

from __future__ import annotations

import os
import socket
from collections import deque
from collections.abc import Iterator

import numpy as np

from ..errors import InputError, require
from .patches import SampleSpec
from .samples import SampleTask, concat_columns

ENGINES = ("local", "ray")


def check_workers(workers) -> int:
    """Number of workers: ``None`` = every core of this machine; else an integer >= 1."""
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    return int(workers)


def split(specs: list[SampleSpec], parts: int) -> list[list[SampleSpec]]:
    """``specs`` cut into at most ``parts`` contiguous non-empty slices of near-equal length."""
    parts = max(1, min(parts, len(specs)))
    bounds = np.linspace(0, len(specs), parts + 1).round().astype(int)
    return [specs[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def _run_slice(task: SampleTask, specs: list[SampleSpec]) -> dict:
    return task(specs)


class Engine:
    """Base: `map_chunks` yields each chunk's columns in order. Use as a context manager."""

    name = ""

    def __init__(self, workers=None, prefetch: int = 2):
        self.workers = check_workers(workers)
        self.prefetch = max(1, int(prefetch))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        """Release the workers."""

    def _submit(self, task, specs):  # returns a handle
        raise NotImplementedError

    def _result(self, handle) -> dict:
        raise NotImplementedError

    def map_chunks(self, task: SampleTask, chunks: list[list[SampleSpec]]) -> Iterator[dict[str, np.ndarray]]:
        """Evaluate every chunk; yield the columns of each, in order, as soon as it is complete."""
        pending = deque()
        todo = iter(chunks)

        def feed():
            for chunk in todo:
                pending.append([self._submit(task, part) for part in split(chunk, self.workers)])
                if len(pending) >= self.prefetch:
                    return

        feed()
        while pending:
            handles = pending.popleft()
            parts = [self._result(h) for h in handles]
            feed()
            yield concat_columns(parts, task.columns)


class LocalEngine(Engine):
    """Processes on this machine (see the module docstring)."""

    name = "local"

    def __init__(self, workers=None, prefetch: int = 2):
        super().__init__(workers, prefetch)
        self._pool = None
        if self.workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            from .._procs import die_with_parent

            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=die_with_parent, initargs=(os.getpid(),))

    def _submit(self, task, specs):
        if self._pool is None:
            return task(specs)
        return self._pool.submit(_run_slice, task, specs)

    def _result(self, handle):
        return handle if self._pool is None else handle.result()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def check_ray_address(address: str) -> None:
    """Raise `InputError` unless a TCP connection to ``host:port`` of ``address`` opens within 3 s."""
    text = str(address)
    if "://" in text:
        text = text.split("://", 1)[1]
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, "6379"
    try:
        port_number = int(port)
    except ValueError:
        raise InputError(f"Ray address {address!r} must be host:port (e.g. 10.0.0.5:6379) or 'auto'") from None
    try:
        socket.create_connection((host or "127.0.0.1", port_number), timeout=3.0).close()
    except OSError as exc:
        reason = exc.strerror or exc.__class__.__name__
        raise InputError(f"cannot reach the Ray cluster at {address!r} ({reason}): start one with "
                         "`ray start --head` or give the right --address") from None


class RayEngine(Engine):
    """Ray tasks (see the module docstring)."""

    name = "ray"

    def __init__(self, workers=None, address: str | None = None, prefetch: int = 2):
        self.ray = require("ray", "ray")
        self._started = False
        if address not in (None, "", "auto"):
            check_ray_address(address)
        if not self.ray.is_initialized():
            try:
                if address:
                    self.ray.init(address=address, log_to_driver=False)
                else:
                    self.ray.init(num_cpus=check_workers(workers), include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                line = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
                raise InputError(f"cannot start or join Ray at {address or 'a local instance'!r}: {line}") from None
            self._started = True
        if workers is None:
            workers = max(1, int(self.ray.cluster_resources().get("CPU", 1)))
        super().__init__(workers, prefetch)
        self._remote = self.ray.remote(num_cpus=1)(_run_slice)
        self._task_ref = None
        self._task = None

    def _submit(self, task, specs):
        if self._task is not task:
            self._task, self._task_ref = task, self.ray.put(task)
        return self._remote.remote(self._task_ref, specs)

    def _result(self, handle):
        return self.ray.get(handle)

    def close(self):
        if self._started and self.ray.is_initialized():
            self.ray.shutdown()
        self._started = False


def check_engine(name: str, workers=None, address: str | None = None) -> None:
    """Validate an engine's arguments without starting anything (`make_engine` starts it)."""
    if name not in ENGINES:
        raise InputError(f"unknown engine {name!r}; expected one of {', '.join(ENGINES)}")
    if name == "local" and address:
        raise InputError("--address applies to the ray engine only; drop it or use --engine ray")
    if workers is not None:
        check_workers(workers)


def make_engine(name: str, workers=None, address: str | None = None) -> Engine:
    """`LocalEngine` or `RayEngine` by name; ``address`` only applies to ``ray``."""
    if name == "local":
        if address:
            raise InputError("--address applies to the ray engine only; drop it or use --engine ray")
        return LocalEngine(workers)
    if name == "ray":
        return RayEngine(workers, address)
    raise InputError(f"unknown engine {name!r}; expected one of {', '.join(ENGINES)}")
