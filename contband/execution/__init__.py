"""Run independent computations (tasks) in parallel; results come back in task order.

API (stable; :mod:`contband.analyses` surfaces and ``contband batch`` build on it)::

    from contband.execution import Task, Failure, run_tasks

    tasks = [Task(backbone, {"system": VacuumString(velocity=v), "amplitude": (0, 0.01)},
                  name=f"v={v:g}") for v in velocities]
    results = run_tasks(tasks, workers=2)            # local processes
    results = run_tasks(tasks, executor=my_pool)     # any concurrent.futures.Executor
    with dask_client(workers=2) as client:           # Dask distributed (optional extra)
        results = run_tasks(tasks, executor=client)

* :class:`Task` ``(function, kwargs, name)`` -- frozen; ``function`` is a module-level
  (picklable) callable and ``kwargs`` its keyword arguments (picklable; a
  :class:`~contband.systems._base.System` is). A task returning a
  :class:`~contband.continuation.branch.Branch` has the branch's run-time
  ``context`` dropped on the worker (it holds the problem and lambdas, which neither
  pickle nor belong in results).
* :func:`run_tasks` ``(tasks, *, workers=None, executor=None, retries=1, on_result=None,
  threads=None) -> list`` returns one entry per task **in task order**: the function's
  result, or a :class:`Failure` ``(name, error, attempts)`` when the task raised on
  every one of its ``1 + retries`` attempts (a local worker process that dies breaks
  the pool: it is restarted, and every task running at that moment loses an attempt).
  Nothing is lost silently. ``on_result(index, task, result_or_failure)`` is called
  in the calling (client) process as each task finishes, in completion order: that is
  where an archive is written (workers never write files).
* ``workers=None`` or ``1`` without ``executor`` runs the tasks one after the other in
  this process; ``workers=N > 1`` uses ``N`` local processes. ``executor`` is any object
  with ``submit(fn, *args) -> future`` whose futures have ``add_done_callback``,
  ``result()`` and ``exception()`` -- every :class:`concurrent.futures.Executor` and a
  ``dask.distributed.Client`` -- and is not shut down by :func:`run_tasks`.
* ``threads``: BLAS/OpenMP threads per task, default 1, in every executor (also in this
  process, restored afterwards). Workers therefore never oversubscribe the cores (use
  ``workers <= cores``), and since the bits of a BLAS result depend on its thread count
  (2 threads vs 1: F changes by 7e-16 on a string backbone, by 8e-9 on a dense one
  whose step sizes then differ; bench_parallel.py) while tasks are otherwise
  deterministic, the results are the same bit for bit whatever the executor and the
  worker count (tested) as long as ``threads`` is the same.

:func:`dask_client` lives in :mod:`contband.execution.dask_backend`, the only module
that imports Dask (``pip install "contband[dask]"``).
"""

from __future__ import annotations

import collections
import logging
import os
import queue
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from contband._core.errors import ParameterError

log = logging.getLogger("contband")

__all__ = ["Failure", "Task", "cores", "dask_client", "limit_threads", "run_tasks"]


@dataclass(frozen=True)
class Task:
    """One independent computation: ``function(**kwargs)``, known by ``name``.

    Attributes
    ----------
    function
        A module-level callable (it is pickled by reference to the workers).
    kwargs
        Its keyword arguments.
    name
        Unique within a batch; names the result (e.g. the branch in an archive).
    """

    function: Callable[..., Any]
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    name: str = "task"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise ParameterError(f"Task function must be callable, got {self.function!r}")
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"Task name must be a non-empty string, got {self.name!r}")


@dataclass(frozen=True)
class Failure:
    """A task that raised on every attempt.

    Attributes
    ----------
    name
        The task's name.
    error
        One line: exception type and message.
    attempts
        How many times it was tried.
    """

    name: str
    error: str
    attempts: int

    @property
    def success(self) -> bool:
        """Always False (a :class:`Branch` result has its own ``success``)."""
        return False


def cores() -> int:
    """Cores this process may use (its CPU affinity, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def limit_threads(n: int | None):
    """Context manager: this process' BLAS/OpenMP pools and analyses use ``n`` threads.

    :func:`contband._core.threads.limit`, the package's thread policy (``None``: its
    automatic choice); the analyses run inside respect it.
    """
    from contband._core import threads as thread_policy

    return thread_policy.limit(n)


@dataclass
class _Outcome:
    """A task's result and the warnings it raised, to be re-emitted in the client.

    ``messages``: ``("log", level, text)`` of the ``contband`` logger and
    ``("warning", category, text)`` of :mod:`warnings`.
    """

    result: Any
    messages: list[tuple[str, Any, str]]


@contextmanager
def _captured():
    """Collect the ``contband`` log records (WARNING and up) and Python warnings.

    A worker process has no handler of its own: its warnings would go to its stderr,
    unformatted and interleaved with the other workers'. They are collected instead and
    re-emitted in the client (:func:`_deliver`), where the command's handlers format
    them -- the same lines whether the task ran here or in a worker. If the task raises,
    they are emitted where they are, as without capture.
    """
    logger = logging.getLogger("contband")
    messages: list[tuple[str, Any, str]] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(("log", record.levelno, record.getMessage()))

    saved = logger.handlers[:], logger.propagate
    logger.handlers[:] = [Collect(logging.WARNING)]
    logger.propagate = False
    ok = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            yield messages
        ok = True
    finally:
        logger.handlers[:], logger.propagate = saved
        messages.extend(("warning", w.category, str(w.message)) for w in caught)
        if not ok:
            _emit(messages, "")


def _emit(messages, prefix: str) -> None:
    for kind, what, text in messages:
        if kind == "log":
            log.log(what, "%s%s", prefix, text)
        else:
            warnings.warn(f"{prefix}{text}", what, stacklevel=2)


def _deliver(task: Task, out: Any) -> Any:
    """The result of ``out``, after re-emitting its task's warnings (named by the task)."""
    if isinstance(out, _Outcome):
        _emit(out.messages, f"{task.name}: ")
        return out.result
    return out


def _call(task: Task, threads: int | None) -> _Outcome:
    """Run ``task`` (module level: picklable to the workers); ``threads=None``: as set."""
    with _captured() as messages:
        if threads is None:
            result = task.function(**dict(task.kwargs))
        else:
            with limit_threads(threads):
                result = task.function(**dict(task.kwargs))
    context = getattr(result, "context", None)
    if isinstance(context, dict):
        result.context = {}  # run-time objects (problem, lambdas): not results, do not pickle
    return _Outcome(result, messages)


def _failure_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def _check(tasks: Sequence[Task], workers, retries) -> list[Task]:
    tasks = list(tasks)
    for t in tasks:
        if not isinstance(t, Task):
            raise ParameterError(f"run_tasks expects Task objects, got {type(t).__name__}")
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"task names must be unique; repeated: {', '.join(dup)}")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    if int(retries) != retries or retries < 0:
        raise ParameterError(f"retries must be an integer >= 0, got {retries!r}")
    return tasks


def run_tasks(tasks: Sequence[Task], *, workers: int | None = None, executor=None,
              retries: int = 1, on_result: Callable[[int, Task, Any], None] | None = None,
              threads: int | None = None) -> list[Any]:
    """Run ``tasks``; return their results (or :class:`Failure`) in task order.

    Parameters
    ----------
    tasks
        :class:`Task` objects with unique names.
    workers
        Local worker processes (default 1: in this process, sequentially). Ignored
        with ``executor`` except for the default thread share.
    executor
        A :class:`concurrent.futures.Executor` or ``dask.distributed.Client`` to use
        instead of local processes; it is left running.
    retries
        Further attempts of a task that raised (or whose worker died).
    on_result
        ``on_result(index, task, result)`` in this process as each task ends (result
        is a :class:`Failure` when it failed).
    threads
        BLAS threads per task (default 1; see the module docstring).

    Returns
    -------
    list
        ``results[i]`` belongs to ``tasks[i]``.
    """
    tasks = _check(tasks, workers, retries)
    threads = 1 if threads is None else int(threads)
    if threads < 1:
        raise ParameterError(f"threads must be an integer >= 1, got {threads}")
    if executor is None and (workers or 1) == 1:
        return _run_here(tasks, retries, on_result, threads)
    if executor is None:
        if workers > cores():
            log.warning("%d workers on %d cores: they will compete for the cores",
                        workers, cores())
        pool = _LocalPool(min(int(workers), max(1, len(tasks))))
        try:
            out = _run_on(pool, tasks, retries, on_result, threads)
        except BaseException:  # Ctrl-C, or an error in on_result: stop the workers now
            pool.shutdown(kill=True)
            raise
        pool.shutdown()
        return out
    if isinstance(executor, ThreadPoolExecutor):
        # threads share this process's thread pools: limit them once, around the batch
        with limit_threads(threads):
            return _run_on(executor, tasks, retries, on_result, None)
    return _run_on(executor, tasks, retries, on_result, threads)


def _run_here(tasks, retries, on_result, threads) -> list[Any]:
    results: list[Any] = []
    for i, task in enumerate(tasks):
        for attempt in range(1, retries + 2):
            try:
                out = _deliver(task, _call(task, threads))
                break
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as exc:  # a task's failure is a result, not a crash
                log.warning("task %s failed (attempt %d): %s", task.name, attempt,
                            _failure_text(exc))
                log.debug("%s", traceback.format_exc())
                out = Failure(task.name, _failure_text(exc), attempt)
        results.append(out)
        if on_result is not None:
            on_result(i, task, out)
    return results


class _LocalPool:
    """Local worker processes that can be restarted when one of them dies."""

    def __init__(self, n: int) -> None:
        self.n = n
        self._pool = self._new()

    def _new(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        # forkserver: workers fork from a clean server that imported contband once
        # (fast start, and no fork of this process's BLAS or pyfftw threads)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["contband"])
        return ProcessPoolExecutor(max_workers=self.n, mp_context=ctx)

    def submit(self, fn, *args):
        """Submit ``fn(*args)``."""
        return self._pool.submit(fn, *args)

    def renew(self) -> None:
        """Replace a broken pool by a new one."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new()

    def shutdown(self, kill: bool = False) -> None:
        """Stop the workers (pending tasks are cancelled; ``kill``: running ones too)."""
        if kill:
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)


def _run_on(executor, tasks, retries, on_result, threads) -> list[Any]:
    """Submit every task to ``executor``; collect results as they complete.

    A local worker that dies (killed, out of memory) breaks the whole pool and every task
    in it. The culprit is not known then, so those tasks are not charged an attempt: they
    become *suspects* and run again one at a time, alone in a fresh pool, after the
    others; a suspect that breaks the pool alone is the culprit and is charged.
    """
    done: queue.Queue = queue.Queue()
    results: list[Any] = [None] * len(tasks)
    attempts = [0] * len(tasks)
    current: dict[int, Any] = {}  # task index -> its live future
    suspects: collections.deque[int] = collections.deque()
    solo: list[int] = []  # the suspect running alone, if any

    def submit(i: int) -> None:
        attempts[i] += 1
        try:
            fut = executor.submit(_call, tasks[i], threads)
        except BrokenProcessPool as exc:  # broke meanwhile: handled like a broken future
            fut = Future()
            fut.set_exception(exc)
        current[i] = fut
        fut.add_done_callback(lambda f, i=i: done.put((i, f)))

    def pump() -> None:
        """Run the next suspect alone once the pool is idle."""
        if not solo and suspects and not current:
            solo.append(suspects.popleft())
            submit(solo[0])

    def finish(i: int, out) -> None:
        current.pop(i, None)
        results[i] = out
        if on_result is not None:
            on_result(i, tasks[i], out)

    def broken(j: int) -> Failure:
        return Failure(tasks[j].name, "BrokenProcessPool: a worker process died", attempts[j])

    for i in range(len(tasks)):
        submit(i)
    while current or suspects:
        pump()
        i, fut = done.get()
        if current.get(i) is not fut:
            continue  # an attempt superseded by a resubmission
        alone = solo == [i]
        if alone:
            solo.clear()
        try:
            finish(i, _deliver(tasks[i], fut.result()))
            continue
        except (KeyboardInterrupt, SystemExit):
            raise
        except BrokenProcessPool:
            log.warning("a worker process died")
            renew = getattr(executor, "renew", None)  # a user's pool stays broken
            if renew is not None:
                renew()
            lost = sorted(current)
            culprit = lost if len(lost) == 1 or alone else []
            for j in lost:
                current.pop(j)
                if renew is None or (j in culprit and attempts[j] > retries):
                    finish(j, broken(j))
                    continue
                if j not in culprit:
                    attempts[j] -= 1  # died with others: not known to be its fault
                suspects.append(j)
            continue
        except Exception as exc:  # noqa: BLE001 - a task's failure is a result
            text = _failure_text(exc)
        log.warning("task %s failed (attempt %d): %s", tasks[i].name, attempts[i], text)
        if attempts[i] <= retries:
            current.pop(i, None)
            if alone:
                suspects.appendleft(i)
            else:
                submit(i)
        else:
            finish(i, Failure(tasks[i].name, text, attempts[i]))
    return results


def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A ``dask.distributed.Client``: to ``scheduler`` or to a loopback ``LocalCluster``.

    See :func:`contband.execution.dask_backend.dask_client`.
    """
    from contband.execution.dask_backend import dask_client as _client

    return _client(scheduler, workers)
