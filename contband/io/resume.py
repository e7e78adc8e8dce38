"""Resume interrupted runs from their archive: the exact restart state of a branch.

A branch is continued from a stored point whose continuation state is fully known, so
that the resumed run computes the same points, bit for bit, as an uninterrupted one:

* the point ``p`` itself (``u``, ``lam``, ``tangent``, ``s``, ``det_sign``: stored
  exactly) and the step the continuer takes next: ``_next_step(p.ds, p.iterations)``
  after a regular point, ``p.ds`` after a point where the tracer (re)started the
  continuer (its first point, or one where the harmonic count changed); event values
  are recomputed from ``p``;
* the harmonic count of ``p`` and the harmonic control's state after ``p`` (the
  ``control`` array stored with every point: counters, the last estimates);
* the point budget: ``max_points`` counts every point of the branch, the stored ones
  included, so it needs no correction.

Located special points (LP, BP, ...) are never restart points: they are recomputed from
the regular point before them.
"""

from __future__ import annotations

import inspect
import logging
import math
from dataclasses import dataclass
from typing import Any

from contband._core.errors import ArchiveError, ParameterError
from contband._core.status import Status
from contband.continuation.branch import Branch, Point
from contband.continuation.options import StepOptions
from contband.io.calls import decode_call
from contband.io.records import BranchRecord, record_point
from contband.io.writer import ArchiveWriter

log = logging.getLogger("contband")

#: Statuses of branches that :func:`resume` continues.
UNFINISHED = (Status.RUNNING.name, Status.STOPPED_BY_USER.name)


@dataclass
class ResumeState:
    """Where :func:`~contband.analyses.tracer.trace` continues a stored branch.

    Attributes
    ----------
    points
        The stored points up to and including the restart point (the branch's first
        points; the last one is where the continuer goes on from).
    n_harmonics
        Harmonic count at the restart point.
    ds
        The step the continuer takes next from the restart point.
    new_segment
        The restart point is where the tracer (re)started the continuer: its first point
        or one where the harmonic count changed.
    """

    points: list[Point]
    n_harmonics: int
    ds: float
    new_segment: bool


def resume_state(rec: BranchRecord, branch: Branch):
    """The :class:`ResumeState` of stored branch ``rec``, or None.

    ``branch`` is the new run's branch at the tracer's start (its ``settings`` have the
    step options and the continuer). None means: nothing usable is stored; compute the
    branch again from its start.
    """
    from contband.analyses.tracer import CONTINUERS

    pts = rec.points
    n0 = int(rec.attrs.get("first_index", 0))
    if len(pts) <= n0 or any(p["u"] is None for p in pts):
        return None
    step = StepOptions(**branch.settings["step"])
    by_name = {cls.__name__: cls for cls in CONTINUERS.values()}
    cls = by_name.get(branch.settings.get("continuer"))
    if cls is None:  # a user's Continuer instance: its step rule is unknown here
        return None
    cont = cls(step=step)
    harm = [int(p["data"].get("harmonics", -1)) for p in pts]
    for i in range(len(pts) - 1, n0 - 1, -1):
        p = pts[i]
        if p["label"] or p.get("control") is None or not math.isfinite(p["lam"]):
            continue  # located special point, or no stored control state
        new_segment = i == n0 or harm[i] != harm[i - 1]
        ds = p["ds"] if new_segment else cont._next_step(p["ds"], p["iterations"])
        log.info("resuming branch '%s' at point %d of %d", rec.name, i, len(pts))
        return ResumeState([record_point(q) for q in pts[:i + 1]], harm[i], float(ds),
                           new_segment)
    return None


def _accepts(fn, name: str) -> bool:
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def resume(path, *, workers: int | None = None, executor=None, retries: int = 1,
           progress=None, threads: int | None = None) -> dict[str, Any]:
    """Continue every unfinished branch and surface task of the archive ``path``.

    Branches whose status is ``RUNNING`` (killed) or ``STOPPED_BY_USER`` are continued
    from their stored state; pending, interrupted or failed surface tasks are computed
    (in parallel with ``workers`` or ``executor``), and a surface's index branch is
    written once all its tasks have ended, as in an uninterrupted run. Returns
    ``{"branches": [...], "tasks": n, "failed": [...], "written": bool, "stopped":
    bool}`` (nothing to do: the file is left as it is). ``threads``: BLAS threads per
    task, as in :func:`~contband.execution.run_tasks`.

    An interrupt (Ctrl-C) stops the whole resume: what finished is written (the
    interrupted branch and tasks stay unfinished, for the next resume) and the result
    has ``stopped=True``.

    Raises
    ------
    ArchiveError
        When something unfinished cannot be resumed (no stored call, or its model
        class cannot be imported), before anything is computed.
    """
    from contband.execution import check_execution

    if progress is not None and not callable(progress):
        raise ParameterError(f"progress must be callable, got {type(progress).__name__}")
    check_execution(workers, retries, threads)  # before the archive is opened
    writer = ArchiveWriter(path, resume=True)
    with writer:
        plan, jobs = _plan(writer, path)
        done, failed, n_tasks = [], [], 0
        stopped = False
        try:
            for name, fn, kwargs in plan:
                writer.plan_resume(name, resume_state)
                extra = {"progress": progress} if progress and _accepts(fn, "progress") else {}
                done.append(fn(**kwargs, sink=writer, **extra))
                if done[-1].status is Status.STOPPED_BY_USER:
                    raise KeyboardInterrupt  # the whole resume stops with the branch
            n_tasks, failed = _run_surfaces(writer, jobs, workers, executor, retries,
                                            threads)
        except KeyboardInterrupt:
            stopped = True
        writer.close(done)
    return {"branches": done, "tasks": n_tasks, "failed": failed,
            "written": writer.written, "stopped": stopped}


def _plan(writer, path):
    """What to compute again: ``[(branch name, fn, kwargs)]`` and ``[(surface, tasks)]``."""
    from contband.execution import Task

    st = writer.state
    plan = []
    for name, rec in st.branches.items():
        if rec.status not in UNFINISHED:
            continue
        call = rec.attrs.get("call")
        if not call:
            raise ArchiveError(f"branch '{name}' of {path} cannot be resumed: "
                               f"{rec.attrs.get('resumable') or 'no stored call'}; "
                               f"run its command again")
        fn, kwargs = decode_call(call, f"branch '{name}'")
        if not _accepts(fn, "sink"):
            raise ArchiveError(f"cannot resume branch '{name}': "
                               f"{call['function']} does not accept sink=")
        plan.append((name, fn, kwargs))
    jobs = []
    for sname, sur in st.surfaces.items():
        tasks = []
        for t in sur.tasks:
            if t["status"] == "done":
                continue
            if not t.get("call"):
                raise ArchiveError(f"task '{t['name']}' of surface '{sname}' cannot be "
                                   f"resumed: {t.get('message') or 'no stored call'}")
            fn, kwargs = decode_call(t["call"], f"task '{t['name']}'")
            tasks.append(Task(fn, kwargs, t["name"]))
        if tasks:
            jobs.append((sname, tasks))
    return plan, jobs


def _run_surfaces(writer, jobs, workers, executor, retries, threads) -> tuple[int, list]:
    """Compute the unfinished tasks of every surface; stored as each one ends."""
    from contband.execution import run_tasks

    n_tasks, failed = 0, []
    for sname, tasks in jobs:
        callback = writer.surface(sname, tasks)
        results = run_tasks(tasks, workers=workers, executor=executor, retries=retries,
                            on_result=callback, threads=threads)
        n_tasks += len(tasks)
        failed += [r for r in results if not isinstance(r, Branch)]
    return n_tasks, failed


__all__ = ["UNFINISHED", "ResumeState", "resume", "resume_state"]
