"""State that a run builds up as it goes lives for that run only, not for the process.

Some caches hold values whose bits depend on the order in which they were filled: the
certified reduced basis of the fluid (:class:`~contband.systems.fluid.reduced.
CondensationBasis`) grows with the frequencies a branch asks for, and the condensed
operator it returns at a frequency depends, at the level of rounding (1e-16 relative),
on the basis it finds. Kept for the whole process (as they were), such caches made a
branch's bits depend on what had run before it in the same process: in a pool of
workers, on which worker the scheduler handed it to, and so on completion order (two
runs of ``contband reproduce`` differed by 1e-16, enough to change a step decision and
the number of points of a Fig. 7 level set); a section run again after an interrupt
differed from the uninterrupted run.

So every analysis (:func:`contband._core.threads.managed`, the tracer) and every task
of :func:`contband.execution.run_tasks` runs in a *run* (:func:`run`), which owns such
state (:func:`cached`): an analysis called inside another shares the outer one's run (a
backbone that starts a parameter continuation is one computation); a task always starts
a fresh one, so its bits do not depend on the worker, the executor or the worker count.
Outside any run (a system's methods called directly) a process-wide store is used, as
before. The store is per thread (tasks of a thread pool do not share a growing basis).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Hashable, Iterator
from typing import Any

_state = threading.local()
_process: dict[Hashable, Any] = {}  # outside any run


@contextlib.contextmanager
def run(fresh: bool = False) -> Iterator[dict[Hashable, Any]]:
    """Run the block in a run: the current one, or a new one if none (or ``fresh``)."""
    outer = getattr(_state, "store", None)
    if outer is not None and not fresh:
        yield outer
        return
    _state.store = store = {}
    try:
        yield store
    finally:
        _state.store = outer


def active() -> bool:
    """Whether the calling thread is inside a run."""
    return getattr(_state, "store", None) is not None


def cached(key: Hashable, build: Callable[[], Any]) -> Any:
    """The run's value under ``key``, built by ``build()`` on first use in the run."""
    store = getattr(_state, "store", None)
    if store is None:
        store = _process
    try:
        return store[key]
    except KeyError:
        value = store[key] = build()
        return value


def clear_process() -> None:
    """Forget what was cached outside any run (e.g. to time a cold start)."""
    _process.clear()
