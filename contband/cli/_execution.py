"""Execution options shared by the commands that run many tasks (``batch``, ``resume``, ...).

``add_execution_arguments(parser)`` adds ``--workers N``, ``--executor process|dask``,
``--scheduler tcp://HOST:PORT``, ``--dashboard HOST:PORT`` and ``--retries K``;
:func:`check_execution` refuses the combinations that cannot work and
:func:`check_tasks` the runs that cannot fit (memory of the results and of the
workers, room for the archive), before anything starts. ``executor_from_args(args)`` is
a context manager yielding the keyword arguments of :func:`contband.execution.run_tasks`
(``workers``, ``executor``, ``retries``, ``threads``), with a Dask client (and, without
``--scheduler``, a loopback ``LocalCluster``) open meanwhile.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from contband._core.errors import ParameterError
from contband.cli._common import (
    MAX_RETRIES,
    MAX_TASKS,
    bounded_int,
    check_run_size,
    given,
    harmonic_span,
)


def add_execution_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--executor``, ``--scheduler``, ``--dashboard`` and ``--retries``."""
    g = p.add_argument_group("execution")
    g.add_argument("--workers", type=bounded_int(1, _max_workers, " (4 per core)"),
                   default=None,
                   help="parallel worker processes (default 1: in this process); with "
                        "--executor dask and no --scheduler, the LocalCluster's workers")
    g.add_argument("--executor", choices=("process", "dask"), default="process",
                   help="local processes (default) or Dask distributed "
                        "(pip install \"contband[dask]\")")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="Dask scheduler to use (default: a LocalCluster on 127.0.0.1)")
    g.add_argument("--dashboard", default=None, metavar="HOST:PORT",
                   help="with --executor dask and no --scheduler: serve the LocalCluster's "
                        "dashboard there (default: none; e.g. 127.0.0.1:8787)")
    g.add_argument("--retries", type=bounded_int(0, MAX_RETRIES), default=1,
                   help="further attempts of a task that failed (default 1)")


def _max_workers() -> int:
    from contband.execution import cores

    return 4 * cores()


def check_execution(args) -> None:
    """The combinations of the execution options, before anything starts."""
    if args.scheduler is not None and args.executor != "dask":
        raise ParameterError("--scheduler needs --executor dask")
    if args.dashboard is not None and (args.executor != "dask" or args.scheduler):
        raise ParameterError("--dashboard applies to --executor dask without --scheduler "
                             "(the LocalCluster started here)")
    if args.scheduler is not None and given(args, "workers"):
        raise ParameterError("--workers cannot be used with --scheduler: the scheduler's "
                             "cluster has its own workers")
    threads = getattr(args, "threads", None)
    if threads and (args.workers or 1) * threads > 4 * _cores():
        raise ParameterError(f"--workers {args.workers} with --threads {threads} would run "
                             f"{args.workers * threads} threads on {_cores()} cores; lower one "
                             f"of them")


def _cores() -> int:
    from contband.execution import cores

    return cores()


def check_tasks(args, model, kw: dict, n_tasks: int, analysis: str) -> None:
    """Limits of a run of ``n_tasks`` branches: memory (results, workers) and disk."""
    from contband._core.resources import require_memory
    from contband.analyses._common import defaults

    check_execution(args)
    if not 1 <= n_tasks <= MAX_TASKS:
        raise ParameterError(f"a run has 1 to {MAX_TASKS} tasks, got {n_tasks}")
    points = kw.get("max_points") or defaults(analysis).step.max_points
    h0, h1 = harmonic_span(kw["harmonics"], kw.get("h_range", (4, 32)))
    check_run_size(model, h0, h1, points, n_tasks, out=getattr(args, "out", None),
                   what=f"the {n_tasks} {analysis}(s)")
    need, detail = model.analysis_memory(h0)
    workers = min(args.workers or 1, n_tasks)
    if workers > 1:
        require_memory(need * workers, f"{workers} workers, each an analysis of model "
                                       f"'{model.name}' ({detail}); lower --workers")


@contextmanager
def executor_from_args(args) -> Iterator[dict[str, Any]]:
    """Keyword arguments for :func:`~contband.execution.run_tasks` from the options."""
    check_execution(args)
    workers = args.workers or 1
    threads = getattr(args, "threads", None)
    if args.executor == "dask":
        from contband.execution import dask_client

        with dask_client(args.scheduler, args.workers, dashboard=args.dashboard) as client:
            yield {"executor": client, "retries": args.retries, "threads": threads}
        return
    yield {"workers": workers, "retries": args.retries, "threads": threads}
