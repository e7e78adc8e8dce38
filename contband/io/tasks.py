"""Running the tasks of a surface into an archive: :func:`surface_runner`."""

from __future__ import annotations

from typing import Any

from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.continuation.branch import Branch
from contband.io.writer import ArchiveWriter, failed_branch


def surface_runner(writer: ArchiveWriter | None, name: str = "surface", *,
                   interrupted: str = "raise", **execution):
    """``runner(tasks, workers)`` for :func:`contband.analyses.surface.surface`.

    The backbones run through :func:`contband.execution.run_tasks` with ``execution``
    (``workers``, ``executor``, ``retries``); each finished one is stored in the surface
    group ``name`` of ``writer`` at once (a killed run keeps it, ``contband resume``
    computes the rest), and the surface's index branch once all have ended
    (``runner.declare``, called by ``surface``). A task that failed every attempt is
    recorded as failed in the archive and comes back as an empty branch that says why.

    An interrupt (Ctrl-C, SIGTERM) stops every backbone; with ``interrupted="raise"``
    (default) the ``KeyboardInterrupt`` goes on, with ``"return"`` the runner returns
    every backbone, the unfinished ones as ``STOPPED_BY_USER`` branches (the finished
    points of an interrupted one are kept), for a caller that reports them.
    """
    from contband.execution import Task, run_tasks

    if interrupted not in ("raise", "return"):
        raise ParameterError(f"interrupted must be 'raise' or 'return', got {interrupted!r}")
    declared: dict[str, Branch] = {}

    def declare(surface) -> None:
        declared["index"] = surface.index_branch()

    def runner(tasks, workers):
        jobs = [Task(fn, kwargs, job) for fn, kwargs, job in tasks]
        store = None
        if writer is not None:
            store = writer.surface(name, jobs, parameter="velocity",
                                   values=[kw["velocity"] for _, kw, _ in tasks],
                                   index=declared.get("index"))
        got: dict[int, Any] = {}

        def on_result(i, task, result):
            got[i] = result
            if store is not None:
                store(i, task, result)

        try:
            run_tasks(jobs, on_result=on_result, **execution)
        except KeyboardInterrupt:
            if interrupted == "raise":
                raise
        out = []
        for i, job in enumerate(jobs):
            r = got.get(i)
            if r is None:  # not computed: the run was interrupted
                r = Branch(name=job.name, status=Status.STOPPED_BY_USER)
                r.settings.update(velocity=job.kwargs["velocity"],
                                  refusal="not computed (interrupted)")
            elif not isinstance(r, Branch):  # a Failure: recorded in the archive
                r = failed_branch(job.name, job.kwargs["velocity"],
                                  getattr(r, "error", repr(r)))
            out.append(r)
        return out

    runner.declare = declare
    return runner
