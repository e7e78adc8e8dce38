"""How many BLAS/OpenMP threads contband's own solves use (threadpoolctl).

OpenBLAS starts one busy-waiting thread per core. The HB solves are mostly many small
factorizations, where extra threads only wait, and on a loaded machine a waiting thread
holds a core that another process needs: the CLI was measured 10-90 times slower with
the default thread count than with one thread on a two-core machine with one core busy
(studies/benchmarks/README.md, "Threads"). The policy, in order of precedence:

1. :func:`set_threads` (or ``contband --threads N``, or :func:`limit` for one block):
   exactly that many threads inside contband's solves;
2. an ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` set in the
   environment the process started with (read when contband is imported): contband
   leaves the thread pools alone (the user is in control). A variable set later, by a
   library, does not count: it does not resize pools that exist already, and Dask's
   local cluster sets all three to 1 in the client process for its workers (the policy
   then left every later analysis at the default thread count: a test of the
   formulations section took 486 s of CPU after the Dask tests instead of 30 s);
3. otherwise automatic: one thread, at every size. It used to be as many threads as
   there were idle cores when a large analysis (2000 dense unknowns) started, which made
   the results depend on the load: OpenBLAS's products and LUs round differently with
   another thread count (a 2500² LU, a matrix product, a dense solve, the norm of 2e5
   entries: none kept its bits between 1 and 2 threads), enough to change a step
   decision. One thread is also what every task of
   :func:`contband.execution.run_tasks` uses, so an analysis computes the same bits
   alone, in a batch, in a worker and under any load; on a loaded machine it is also the
   faster choice (a 2500² LU took 1.49 times as long with 2 threads at load 4, a 3100²
   one 1.19 times). More threads are the user's choice (1. or 2.).

The limits apply while an analysis runs (:func:`solving`), and while any other entry point
that runs dense linear algebra of its own runs (:func:`managed`: linear modes, Floquet
multipliers, the fluid's modes and added masses, the rotating wave, ``reproduce``; two
threads there made a linear-mode computation 5.4 times slower on a loaded 2-core
machine), and are restored afterwards, so contband does not change the thread count of
the user's own numpy code. A worker
process of a parallel study calls :func:`set_threads` once (e.g. with
``cores // workers``) or wraps its work in :func:`limit`.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import os
import threading

from contband._core import scope
from contband._core.errors import ParameterError

#: Environment variables that, when set, leave the thread pools to the user.
ENV_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Their values when contband was imported (the user's; see the module docstring).
USER_ENVIRONMENT = {v: os.environ.get(v) for v in ENV_VARIABLES}

_state = threading.local()  # the plan of the running analysis (per thread)
_setting: int | None = None
_controller = None


def set_threads(n: int | None) -> None:
    """Use ``n`` BLAS/OpenMP threads in contband's solves (``None``: automatic policy).

    An explicit setting overrides the environment variables. It is process-wide, so a
    worker process of a parallel run calls it once with its share of the cores.
    """
    global _setting
    _setting = _validate(n)


def get_threads() -> int | None:
    """The explicit setting of :func:`set_threads` (``None`` when automatic)."""
    return _setting


#: Most BLAS/OpenMP threads of a setting (:func:`set_threads`, :func:`limit_threads`, the
#: ``threads`` of a run's tasks, which may run on a cluster's larger machines). The command
#: line's ``--threads`` is bounded by the cores of the process instead.
MAX_THREADS = 4096


def _validate(n):
    if n is None:
        return None
    from contband._core.checks import integer, show

    try:
        return integer("threads", n, 1, MAX_THREADS)
    except ParameterError:
        raise ParameterError(f"threads must be an integer >= 1 and <= {MAX_THREADS} (or None: "
                             f"automatic), got {show(n)}") from None


def user_controls_threads() -> bool:
    """True when one of :data:`ENV_VARIABLES` was set at import (then the policy is off)."""
    return any(USER_ENVIRONMENT.values())


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, else the CPU count; at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def automatic_threads(size: int, sparse: bool) -> int:
    """Threads the automatic policy gives a problem of ``size`` unknowns: one (see above).

    Never a count read from the load: the bits of the result depend on it.
    """
    return 1


def planned_threads(size: int, sparse: bool) -> int | None:
    """Threads contband will use for such a problem (``None``: left to the environment)."""
    if _setting is not None:
        return _setting
    if user_controls_threads():
        return None
    return automatic_threads(size, sparse)


def _pools():
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()  # libraries loaded so far (numpy, scipy)
    return _controller


@contextlib.contextmanager
def limit(n: int | None):
    """Run the block with ``n`` BLAS/OpenMP threads (``None``: the automatic policy).

    Also makes ``n`` the setting for the analyses run inside the block; both are
    restored on exit. Usable in worker processes.
    """
    global _setting
    n = _validate(n)
    before = _setting
    _setting = n
    try:
        if n is None:
            yield
        else:
            with _pools().limit(limits=n):
                yield
    finally:
        _setting = before


class _Plan:
    """The thread limit of one running analysis; :meth:`update` follows its size."""

    def __init__(self) -> None:
        self.threads: int | None = None
        self.size: tuple[int, bool] = (0, False)
        self._first = None

    def update(self, size: int, sparse: bool) -> None:
        """Re-apply the policy after the problem changed size (e.g. a new harmonic count)."""
        self.size = (size, sparse)
        n = planned_threads(size, sparse)
        if n is None or n == self.threads:
            return
        limiter = _pools().limit(limits=n)
        if self._first is None:
            self._first = limiter  # it restores the limits found before the analysis
        self.threads = n

    def close(self) -> None:
        if self._first is not None:
            self._first.restore_original_limits()


@contextlib.contextmanager
def solving(size: int, sparse: bool):
    """Apply the policy to one analysis of ``size`` unknowns; yield its plan.

    Inside another analysis (e.g. the backbone that starts a parameter continuation) the
    running plan is updated for the inner size and set back afterwards. The limits found
    before the outermost analysis are restored on exit.
    """
    outer = getattr(_state, "plan", None)
    if outer is not None:
        before = outer.size
        outer.update(size, sparse)
        try:
            yield outer
        finally:
            outer.update(*before)
        return
    plan = _state.plan = _Plan()
    try:
        plan.update(size, sparse)
        yield plan
    finally:
        _state.plan = None
        plan.close()


def managed(fn):
    """Decorator: run an analysis, or any entry point with linear algebra, under the policy.

    It runs with the policy for a small problem (one thread by default); the
    :func:`solving` of a continuation inside then follows the size of its problem.
    """
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:  # an unknown or missing argument: one line with the valid names
            signature.bind(*args, **kwargs)
        except TypeError as exc:
            from contband._core.errors import ParameterError

            valid = ", ".join(n for n, p in signature.parameters.items()
                              if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))
            raise ParameterError(f"{fn.__name__}() {exc}; valid arguments: {valid}") from None
        with scope.run(), solving(0, False):  # the run's own caches (contband._core.scope)
            return fn(*args, **kwargs)
    return wrapper


#: ``contband.limit_threads``: the public name of :func:`limit`.
limit_threads = limit
