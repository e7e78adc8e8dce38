"""Resume interrupted runs from their archive: the exact restart state of a branch.

A branch is continued from a stored point whose continuation state is fully known, so
that the resumed run computes the same points, bit for bit, as an uninterrupted one:

* the point ``p`` itself (``u``, ``lam``, ``tangent``, ``s``, ``det_sign``: stored
  exactly) and the step the continuer takes next: ``_next_step(p.ds, p.iterations)``
  after a regular point, ``p.ds`` after a point where the harmonic count changed (the
  tracer restarts the continuer there); event values are recomputed from ``p``;
* the harmonic count of ``p`` and the harmonic control's counter of consecutive points
  with a small :math:`\\varepsilon_2`: ``p`` is a point where it is zero (or does not
  matter: fixed count, or already at ``h_min``), so points after the last such point
  are recomputed;
* the point budget left: the tracer's ``max_points`` minus the points since the start,
  counted the way the tracer counts them.

Located special points (LP, BP, ...) are never restart points: they are recomputed from
the regular point before them.
"""

from __future__ import annotations

import inspect
import logging
from typing import Any

from contband._core.errors import ArchiveError
from contband._core.status import Status
from contband.continuation.branch import Branch
from contband.continuation.options import StepOptions
from contband.io.records import BranchRecord, record_point

log = logging.getLogger("contband")

#: Statuses of branches that :func:`resume` continues.
UNFINISHED = (Status.RUNNING.name, Status.STOPPED_BY_USER.name)


def resume_state(rec: BranchRecord, branch: Branch):
    """The :class:`~contband.io.archive.ResumeState` of stored branch ``rec``, or None.

    ``branch`` is the new run's branch at the tracer's start (its ``context`` has the
    harmonic control and its ``settings`` the step options). None means: nothing
    usable is stored; compute the branch again from its start.
    """
    from contband.analyses.tracer import CONTINUERS
    from contband.io.archive import ResumeState

    pts = rec.points
    n0 = int(rec.attrs.get("first_index", 0))
    if len(pts) <= n0 or any(p["u"] is None for p in pts):
        return None
    control = branch.context["control"]
    step = StepOptions(**branch.settings["step"])
    by_name = {cls.__name__: cls for cls in CONTINUERS.values()}
    cls = by_name.get(branch.settings.get("continuer"))
    if cls is None:  # a user's Continuer instance: its step rule is unknown here
        return None
    cont = cls(step=step)
    harm = [int(p["data"].get("harmonics", -1)) for p in pts]
    seg_start = n0
    candidates = []  # (index, segment start, regular points in the segment so far)
    regular = 0
    for i in range(n0, len(pts)):
        if i == n0 or harm[i] != harm[i - 1]:
            seg_start, regular = i, 0
            candidates.append((i, seg_start, regular))
            continue
        if pts[i]["label"]:
            continue  # located special point
        regular += 1
        eps2 = float(pts[i]["data"].get("epsilon2", 0.0))
        if (not control.adaptive or harm[i] <= control.h_min
                or eps2 >= control.low * control.eps2):
            candidates.append((i, seg_start, regular))
    for i, seg, count in reversed(candidates):
        left = step.max_points - (seg - n0) - count
        if left < 1:
            continue
        start = record_point(pts[i])
        if i != seg:
            start.ds = cont._next_step(start.ds, start.iterations)
        log.info("resuming branch '%s' at point %d of %d", rec.name, i, len(pts))
        return ResumeState([record_point(p) for p in pts[:i]], start, harm[i], left)
    return None


def _accepts(fn, name: str) -> bool:
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def resume(path, *, workers: int | None = None, executor=None, retries: int = 1,
           progress=None) -> dict[str, Any]:
    """Continue every unfinished branch and surface task of the archive ``path``.

    Branches whose status is ``RUNNING`` (killed) or ``STOPPED_BY_USER`` are continued
    from their stored state; pending or failed surface tasks are computed (in parallel
    with ``workers`` or ``executor``). Returns ``{"branches": [...], "tasks": n,
    "failed": [...], "written": bool}`` (nothing to do: the file is left as it is).

    Raises
    ------
    ArchiveError
        When something unfinished cannot be resumed (no stored call, or its model
        class cannot be imported), before anything is computed.
    """
    from contband.execution import Task, run_tasks
    from contband.io.archive import ArchiveWriter, decode_call

    writer = ArchiveWriter(path, resume=True)
    with writer:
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
            todo = [t for t in sur.tasks if t["status"] != "done"]
            tasks = []
            for t in todo:
                if not t.get("call"):
                    raise ArchiveError(f"task '{t['name']}' of surface '{sname}' cannot be "
                                       f"resumed: {t.get('message') or 'no stored call'}")
                fn, kwargs = decode_call(t["call"], f"task '{t['name']}'")
                tasks.append(Task(fn, kwargs, t["name"]))
            if tasks:
                jobs.append((sname, tasks))
        done = []
        for name, fn, kwargs in plan:
            writer.plan_resume(name)
            extra = {"progress": progress} if progress and _accepts(fn, "progress") else {}
            done.append(fn(**kwargs, sink=writer, **extra))
        failed = []
        n_tasks = 0
        for sname, tasks in jobs:
            callback = writer.surface(sname, tasks)
            results = run_tasks(tasks, workers=workers, executor=executor, retries=retries,
                                on_result=callback)
            n_tasks += len(tasks)
            failed += [r for r in results if not isinstance(r, Branch)]
        writer.close(done)
    return {"branches": done, "tasks": n_tasks, "failed": failed, "written": writer.written}


__all__ = ["UNFINISHED", "resume", "resume_state"]
