"""Dask distributed for :func:`contband.execution.run_tasks`; the only module importing Dask.

Install with ``pip install "contband[dask]"``. A ``dask.distributed.Client`` satisfies
the executor protocol of :func:`~contband.execution.run_tasks` (``submit`` -> future with
``add_done_callback`` and ``result``), so nothing else is Dask-specific.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from contband._core.errors import ParameterError


def available() -> bool:
    """True when ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """Yield a ``Client`` to ``scheduler`` (``tcp://HOST:PORT``) or to a ``LocalCluster``.

    The local cluster has ``workers`` single-threaded worker processes (default: the
    cores), listens on the loopback interface only and has no dashboard; it and the
    client are closed on exit, and the environment variables its nannies set in this
    process for their workers (``OMP_NUM_THREADS=1`` and the like) are restored then.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError('--executor dask needs Dask distributed: pip install '
                             '"contband[dask]"') from None
    if scheduler is not None:
        if not str(scheduler).startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ParameterError(f"--scheduler must be an address like tcp://HOST:PORT, "
                                 f"got {scheduler!r}")
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ParameterError(f"cannot reach the Dask scheduler {scheduler}: {exc}") \
                from None
        try:
            yield client
        finally:
            client.close()
        return
    from contband.execution import cores

    n = workers or cores()
    saved = dict(os.environ)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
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
