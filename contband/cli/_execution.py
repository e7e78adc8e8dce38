"""Execution options shared by the commands that run many tasks (``batch``, ``resume``, ...).

``add_execution_arguments(parser)`` adds ``--workers N``, ``--executor process|dask``,
``--scheduler tcp://HOST:PORT`` and ``--retries K``; ``executor_from_args(args)`` is a
context manager yielding the keyword arguments of
:func:`contband.execution.run_tasks` (``workers``, ``executor``, ``retries``), with a Dask
client (and, without ``--scheduler``, a loopback ``LocalCluster``) open meanwhile.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from contband._core.errors import ParameterError


def add_execution_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--executor``, ``--scheduler`` and ``--retries`` to ``p``."""
    g = p.add_argument_group("execution")
    g.add_argument("--workers", type=int, default=1,
                   help="parallel worker processes (default 1: in this process); with "
                        "--executor dask and no --scheduler, the LocalCluster's workers")
    g.add_argument("--executor", choices=("process", "dask"), default="process",
                   help="local processes (default) or Dask distributed "
                        "(pip install \"contband[dask]\")")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="Dask scheduler to use (default: a LocalCluster on 127.0.0.1)")
    g.add_argument("--retries", type=int, default=1,
                   help="further attempts of a task that failed (default 1)")


@contextmanager
def executor_from_args(args) -> Iterator[dict[str, Any]]:
    """Keyword arguments for :func:`~contband.execution.run_tasks` from the options."""
    if args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.retries < 0:
        raise ParameterError(f"--retries must be >= 0, got {args.retries}")
    if args.scheduler is not None and args.executor != "dask":
        raise ParameterError("--scheduler needs --executor dask")
    if args.executor == "dask":
        from contband.execution import dask_client

        with dask_client(args.scheduler, args.workers) as client:
            yield {"executor": client, "retries": args.retries}
        return
    yield {"workers": args.workers, "retries": args.retries}
