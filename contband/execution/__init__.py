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
* Every task starts a fresh run (:mod:`contband._core.scope`): what grows as it is used
  (the fluid's reduced bases) is the task's own, so its bits do not depend on the tasks
  its worker ran before (tests/test_reproducible.py).

:func:`dask_client` lives in :mod:`contband.execution.dask_backend`, the only module
that imports Dask (``pip install "contband[dask]"``).
"""

from __future__ import annotations

import collections
import logging
import queue
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from contband._core import interrupts, scope
from contband._core.errors import ParameterError
from contband._core.status import Status
from contband._core.threads import MAX_THREADS, available_cores
from contband.execution._workers import LocalPool, running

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
    """Cores this process may use (its CPU affinity, else the CPU count).

    :func:`contband._core.threads.available_cores`, the leaf the Dask backend reads too.
    """
    return available_cores()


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
    # a fresh run (contband._core.scope): a task's bits do not depend on what ran before
    # it in the same process, so not on the worker, the executor or the worker count
    with scope.run(fresh=True), running(), _captured() as messages:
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
    if len(tasks) > MAX_TASKS:
        raise ParameterError(f"a run has at most {MAX_TASKS} tasks, got {len(tasks)}")
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"task names must be unique; repeated: {', '.join(dup)}")
    check_execution(workers, retries)
    return tasks


def max_workers() -> int:
    """The most local worker processes of one run: 4 per core (as ``--workers``)."""
    return 4 * cores()


#: Most further attempts of a failed task.
MAX_RETRIES = 100
#: Most tasks of one run (:func:`run_tasks`, ``batch --count``, the velocities of ``surface``):
#: every result is kept until the run ends; below it the memory of the results is checked.
MAX_TASKS = 10_000


def check_execution(workers=None, retries=1, threads=None) -> None:
    """Refuse ``workers``, ``retries`` or ``threads`` that are not counts in range.

    One line naming the argument (``workers must be an integer >= 1 and <= 8, got 0``),
    before anything starts: :func:`run_tasks` and :func:`~contband.io.resume.resume`.
    """
    from contband._core import checks

    checks.optional(checks.integer, "workers", workers, 1, max_workers())
    checks.integer("retries", retries, 0, MAX_RETRIES)
    checks.optional(checks.integer, "threads", threads, 1, MAX_THREADS)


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

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C (or SIGTERM under the command line), or a task that returned an
        interrupted result (``status`` ``STOPPED_BY_USER``): the whole run stops. The
        running tasks are asked to stop (local workers get SIGINT and return what they
        finished, within :data:`WIND_DOWN` seconds), ``on_result`` is called for every
        task that returned, and no other task is started.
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
        pool = LocalPool(min(int(workers), max(1, len(tasks))))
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


#: Seconds the running tasks of an interrupted run get to return what they finished.
WIND_DOWN = 10.0


def interrupted(result: Any) -> bool:
    """True for a result that says it was interrupted (``Status.STOPPED_BY_USER``)."""
    return getattr(result, "status", None) is Status.STOPPED_BY_USER


def _run_here(tasks, retries, on_result, threads) -> list[Any]:
    results: list[Any] = []
    for i, task in enumerate(tasks):
        if interrupts.received() is not None:  # stopped between two tasks
            raise KeyboardInterrupt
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
        if interrupted(out):  # the task kept what it finished; the run stops here
            raise KeyboardInterrupt
    return results


def _run_on(executor, tasks, retries, on_result, threads) -> list[Any]:
    """Submit every task to ``executor``; collect results as they complete (:class:`_Batch`)."""
    batch = _Batch(executor, tasks, retries, on_result, threads)
    for i in range(len(tasks)):
        batch.submit(i)
    try:
        batch.collect()
    except KeyboardInterrupt:
        batch.wind_down()
        raise
    return batch.results


class _Batch:
    """The tasks of one :func:`run_tasks` call on an executor, and their futures.

    A local worker that dies (killed, out of memory) breaks the whole pool and every task
    in it. The culprit is not known then, so those tasks are not charged an attempt: they
    become *suspects* and run again one at a time, alone in a fresh pool, after the
    others; a suspect that breaks the pool alone is the culprit and is charged.
    """

    def __init__(self, executor, tasks, retries, on_result, threads) -> None:
        self.executor, self.tasks, self.retries = executor, tasks, retries
        self.on_result, self.threads = on_result, threads
        self.done: queue.Queue = queue.Queue()
        self.results: list[Any] = [None] * len(tasks)
        self.attempts = [0] * len(tasks)
        self.current: dict[int, Any] = {}  # task index -> its live future
        self.suspects: collections.deque[int] = collections.deque()
        self.solo: list[int] = []  # the suspect running alone, if any

    def submit(self, i: int) -> None:
        """Submit task ``i`` (one more attempt)."""
        self.attempts[i] += 1
        try:
            fut = self.executor.submit(_call, self.tasks[i], self.threads)
        except BrokenProcessPool as exc:  # broke meanwhile: handled like a broken future
            fut = Future()
            fut.set_exception(exc)
        self.current[i] = fut
        fut.add_done_callback(lambda f, i=i: self.done.put((i, f)))

    def _pump(self) -> None:
        """Run the next suspect alone once the pool is idle."""
        if not self.solo and self.suspects and not self.current:
            self.solo.append(self.suspects.popleft())
            self.submit(self.solo[0])

    def _finish(self, i: int, out) -> None:
        self.current.pop(i, None)
        self.results[i] = out
        if self.on_result is not None:
            self.on_result(i, self.tasks[i], out)

    def collect(self) -> None:
        """Handle each future as it completes, until every task has a result."""
        while self.current or self.suspects:
            self._pump()
            i, fut = self.done.get()
            if self.current.get(i) is not fut:
                continue  # an attempt superseded by a resubmission
            alone = self.solo == [i]
            if alone:
                self.solo.clear()
            try:
                out = _deliver(self.tasks[i], fut.result())
            except (KeyboardInterrupt, SystemExit):
                raise
            except BrokenProcessPool:
                self._broken(alone)
                continue
            except Exception as exc:  # noqa: BLE001 - a task's failure is a result
                self._failed(i, _failure_text(exc), alone)
                continue
            self._finish(i, out)
            if interrupted(out):  # a task was stopped: so is the run
                raise KeyboardInterrupt

    def _broken(self, alone: bool) -> None:
        log.warning("a worker process died")
        renew = getattr(self.executor, "renew", None)  # a user's pool stays broken
        if renew is not None:
            renew()
        lost = sorted(self.current)
        culprit = lost if len(lost) == 1 or alone else []
        for j in lost:
            self.current.pop(j)
            if renew is None or (j in culprit and self.attempts[j] > self.retries):
                self._finish(j, Failure(self.tasks[j].name, "BrokenProcessPool: a worker "
                                        "process died", self.attempts[j]))
                continue
            if j not in culprit:
                self.attempts[j] -= 1  # died with others: not known to be its fault
            self.suspects.append(j)

    def _failed(self, i: int, text: str, alone: bool) -> None:
        log.warning("task %s failed (attempt %d): %s", self.tasks[i].name, self.attempts[i],
                    text)
        if self.attempts[i] <= self.retries:
            self.current.pop(i, None)
            if alone:
                self.suspects.appendleft(i)
            else:
                self.submit(i)
        else:
            self._finish(i, Failure(self.tasks[i].name, text, self.attempts[i]))

    def wind_down(self) -> None:
        """After an interrupt: cancel what has not started, collect what the running return.

        Local workers get SIGINT (each running task returns its finished points, later
        tasks refuse to start); a task that does not return within :data:`WIND_DOWN`
        seconds is abandoned (it stays unfinished; a second Ctrl-C ends at once). A Dask
        client's futures are cancelled; a user's executor is left to finish its own.
        """
        import time

        for fut in list(self.current.values()):
            fut.cancel()
        if not hasattr(self.executor, "interrupt"):
            cancel = getattr(self.executor, "cancel", None)  # a Dask client
            if cancel is not None:
                try:
                    cancel([f for f in self.current.values() if not f.done()])
                except Exception:  # noqa: BLE001 - the run stops anyway
                    pass
            return
        self.executor.interrupt()
        deadline = time.monotonic() + WIND_DOWN
        while self.current and time.monotonic() < deadline:
            try:
                i, fut = self.done.get(timeout=0.1)
            except queue.Empty:
                continue
            if self.current.get(i) is not fut:
                continue
            self.current.pop(i, None)
            try:
                out = _deliver(self.tasks[i], fut.result())
            except BaseException:  # noqa: BLE001 - cancelled, or stopped before a point
                continue
            self._finish(i, out)


def dask_client(scheduler: str | None = None, workers: int | None = None, *,
                dashboard: str | None = None):
    """A ``dask.distributed.Client``: to ``scheduler`` or to a loopback ``LocalCluster``.

    See :func:`contband.execution.dask_backend.dask_client` (no dashboard unless
    ``dashboard`` gives its address, Dask's logs at WARNING).
    """
    from contband.execution.dask_backend import dask_client as _client

    return _client(scheduler, workers, dashboard=dashboard)
