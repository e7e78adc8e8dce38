"""Dask distributed for :func:`contband.execution.run_tasks`; the only module importing Dask.

Install with ``pip install "contband[dask]"``. A ``dask.distributed.Client`` satisfies
the executor protocol of :func:`~contband.execution.run_tasks` (``submit`` -> future with
``add_done_callback`` and ``result``), so nothing else is Dask-specific.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

from contband._core.errors import ParameterError
from contband._core.threads import available_cores


def available() -> bool:
    """True when ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


#: Loggers of Dask that a run keeps at WARNING (their INFO lines are not results).
DASK_LOGGERS = ("distributed", "dask", "tornado", "bokeh")


@contextmanager
def _quiet_logs() -> Iterator[None]:
    """Dask's loggers at WARNING while the client is open (restored afterwards)."""
    loggers = [logging.getLogger(n) for n in DASK_LOGGERS]
    saved = [lg.level for lg in loggers]
    for lg in loggers:
        if lg.getEffectiveLevel() < logging.WARNING:
            lg.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for lg, level in zip(loggers, saved):
            lg.setLevel(level)


def _check_address(text, what: str, schemes: tuple[str, ...]) -> str:
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{what} must be an address like {schemes[0]}HOST:PORT, got "
                             f"{text!r}")
    if schemes and not text.startswith(schemes):
        raise ParameterError(f"{what} must be an address like {schemes[0]}HOST:PORT, got "
                             f"{text!r}")
    host, sep, port = text.split("://", 1)[-1].rpartition(":")
    if schemes[0] != "inproc://" and (not sep or not port.isdigit() or not 0 <= int(port)
                                      <= 65535):
        raise ParameterError(f"{what} must end in :PORT with a port in 0..65535, got "
                             f"{text!r}")
    return text


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, *,
                dashboard: str | None = None) -> Iterator:
    """Yield a ``Client`` to ``scheduler`` (``tcp://HOST:PORT``) or to a ``LocalCluster``.

    The local cluster has ``workers`` single-threaded worker processes (default: the
    cores), listens on the loopback interface only (scheduler, workers and their HTTP
    endpoints, on free ports) and serves no dashboard unless ``dashboard`` gives its
    address (e.g. ``"127.0.0.1:8787"``; it needs ``bokeh``). Dask's log lines are kept
    at WARNING. The cluster and the client are closed on exit, and the environment
    variables its nannies set in this process for their workers (``OMP_NUM_THREADS=1``
    and the like) are restored then.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError('--executor dask needs Dask distributed: pip install '
                             '"contband[dask]"') from None
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None:
        _check_address(scheduler, "--scheduler", ("tcp://", "tls://", "inproc://",
                                                  "ucx://"))
        if dashboard is not None:
            raise ParameterError("dashboard applies to the LocalCluster, not to a "
                                 "--scheduler of your own")
        with _quiet_logs():
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ParameterError(f"cannot reach the Dask scheduler {scheduler}: "
                                     f"{str(exc).splitlines()[0] if str(exc) else exc}") \
                    from None
            try:
                yield client
            finally:
                client.close()
        return
    n = workers or available_cores()
    show = dashboard is not None
    if show:
        _check_address(dashboard, "--dashboard", ("",))
    saved = dict(os.environ)
    try:
        with _quiet_logs():
            # the scheduler always runs an HTTP server: on a free loopback port without the
            # dashboard's pages unless one is asked for
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", silence_logs=logging.WARNING,
                                   dashboard_address=dashboard if show else "127.0.0.1:0",
                                   scheduler_kwargs={"dashboard": show})
            try:
                client = Client(cluster)
                try:
                    yield client
                finally:
                    client.close()
            finally:
                cluster.close()
    finally:  # only what changed, so that nothing else sees an emptied environment
        for key in set(os.environ) - set(saved):
            del os.environ[key]
        for key, value in saved.items():
            if os.environ.get(key) != value:
                os.environ[key] = value
