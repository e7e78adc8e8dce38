"""Writing an archive crash-safely while a run computes: :class:`ArchiveWriter`.

How a file stays consistent (see ``docs/archive.md``)
-----------------------------------------------------
``run.h5`` is only ever *replaced*, never modified: every write builds the whole HDF5
file in memory (:func:`contband.io.hdf5.encode`), writes it to a temporary file in the
same directory, ``fsync``'s it and ``os.replace``'s it over ``run.h5`` -- atomic on
POSIX, so a reader (or a crash) sees the old file or the new one, never a mixture, and
a failed write (bad name, exception, full disk) leaves the previous archive intact.

While a run computes, each change (a new point, a finished branch or task) is first
appended to the journal ``run.h5.journal`` (:mod:`contband.io.journal`: framed, CRC'd
records; a SIGKILL leaves at most a torn last frame, which is ignored), and the HDF5 file
is re-written from the in-memory state at most every ``snapshot_interval`` seconds (and
never more often than 10 times the time a snapshot takes, so that it costs under ~10 %).
The snapshot records how far into the journal it reaches (``journal_id``,
``journal_offset``); :func:`~contband.io.tables.read` and
:func:`~contband.io.tables.load` add the journal's newer records, so
after a crash they return every finished point. A successful run ends with a final
snapshot and deletes the journal. HDF5's SWMR mode was tried and not used: a file whose
SWMR writer was killed does not open with plain ``h5py.File(path)`` (20 of 20 trials),
and plain appends with ``flush`` left 1 of 20 killed files unreadable
(``studies/benchmarks/archive_kill_experiment.py``).

One writer at a time: the writer holds an exclusive ``fcntl.flock`` on ``run.h5.lock``
(the OS releases it when the process dies, so no lock is ever stale), taken before
anything is written; a second writer fails at once with :class:`ArchiveLockedError`.
"""

from __future__ import annotations

import json
import math
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any

from contband._core.errors import ArchiveWriteError, ParameterError
from contband._core.status import Status
from contband.continuation.branch import Branch, Point
from contband.io import hdf5, journal
from contband.io.calls import try_encode_call
from contband.io.files import (
    Lock,
    check_archive,
    check_output,
    check_space,
    check_writable,
    clean_temporaries,
    drop_journal,
    journal_path,
    replace_atomically,
    write_error,
)
from contband.io.provenance import now, provenance, version
from contband.io.records import (
    ArchiveState,
    BranchRecord,
    branch_attrs,
    branch_record,
    check_name,
    point_record,
)
from contband.io.replay import apply, count_points, state_of


def failed_branch(name: str, velocity, error: str) -> Branch:
    """The empty branch that stands for a surface task that failed every attempt."""
    br = Branch(name=name, status=Status.START_FAILED)
    if velocity is not None:
        br.settings["velocity"] = float(velocity)
    br.settings["refusal"] = f"the task failed: {error}"
    return br


def _index_settings(index: Branch, group: str) -> dict[str, Any]:
    settings = dict(index.settings)
    settings["surface"] = dict(settings.get("surface", {}), group=group)
    return settings



class ArchiveWriter:
    """Writes an archive crash-safely while a run computes (the tracer's ``sink``).

    Parameters
    ----------
    path
        The archive (``.h5``/``.hdf5``).
    force
        Overwrite an existing file that is not a contband archive.
    command
        The command line to record (default ``sys.argv``).
    resume
        Continue the archive at ``path`` (and its journal) instead of replacing it.
    snapshot_interval
        Seconds between re-writes of the HDF5 file during a run (the journal has
        every point at once); 0 re-writes after every change.
    durable
        ``fsync`` the journal after every record (survives power loss, not just a
        killed process; ~4 ms per record here, archive_kill_experiment.py).

    The tracer calls :meth:`on_start`, :meth:`on_point`, :meth:`on_end`; results of
    parallel tasks arrive through :meth:`surface` callbacks; :meth:`close` writes the
    final file. Use it as a context manager: on an exception the file keeps every
    finished point (the branch stays ``RUNNING``: ``contband resume`` continues it).
    """

    def __init__(self, path, *, force: bool = False, command: Sequence[str] | None = None,
                 resume: bool = False, snapshot_interval: float = 2.0,
                 durable: bool = False) -> None:
        from contband._core.checks import number

        self.snapshot_interval = number("snapshot_interval", snapshot_interval,
                                        nonnegative=True)
        if resume:
            self.path = check_archive(path)
            check_writable(path)
            check_space(path)
        else:
            self.path = check_output(path, force)
        self._existed = self.path.exists()
        self._lock = Lock(self.path)
        self._journal: journal.Journal | None = None
        self._durable = bool(durable)
        self._snap: tuple[str, int] | None = None  # time and points of the last snapshot
        try:
            clean_temporaries(self.path)
            self._calls: dict[str, tuple[dict | None, str]] = {}
            self._resume: dict[str, tuple[BranchRecord, Callable]] = {}
            self._streamed: set[str] = set()
            self._pending_call: tuple[dict | None, str] | None = None
            self._last = self._cost = 0.0
            if resume:
                self.state, _ = state_of(self.path)
                self.state.attrs["resumed"] = now()
                if journal_path(self.path).exists():  # fold the journal into the file
                    self._begin()
            else:
                self.state = ArchiveState(provenance(command))
        except BaseException:
            self._release()
            raise

    # -- context manager ---------------------------------------------------------------
    def __enter__(self) -> ArchiveWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._lock.fd < 0:
            return
        try:
            if self._journal is not None:  # not closed: keep the journal for a resume
                self._snapshot(final=False)
        except ArchiveWriteError:
            pass  # the journal still has everything
        finally:
            self._release()

    def _release(self) -> None:
        if self._journal is not None:
            self._journal.close()
        self._lock.release()

    # -- journal and snapshots ---------------------------------------------------------
    def _begin(self) -> None:
        """Replace the file by a consistent snapshot, then open a new journal for it.

        Deferred to the first change, so that a run refused before computing anything
        (bad input) leaves an existing archive as it was.
        """
        jid = uuid.uuid4().hex
        header = {"t": "journal", "id": jid}
        self.state.attrs["journal_id"] = jid
        self.state.attrs["journal_offset"] = len(journal.pack(header))
        self._snapshot()
        try:
            self._journal = journal.Journal(journal_path(self.path), truncate_to=0,
                                            durable=self._durable)
            self._journal.append(header)
        except OSError as exc:
            self._journal = None
            raise write_error(journal_path(self.path), exc, self._on_disk()) from None

    def _record(self, rec: dict[str, Any]) -> None:
        from contband._core import interrupts

        with interrupts.deferred():  # a record is journalled and applied, or neither
            if self._journal is None:
                self._begin()
            try:
                offset = self._journal.append(rec)
            except OSError as exc:
                raise write_error(journal_path(self.path), exc, self._on_disk()) from None
            self.state.attrs["journal_offset"] = offset
            apply(self.state, rec)
            now = time.perf_counter()
            if now - self._last >= max(self.snapshot_interval, 10.0 * self._cost):
                self._snapshot()

    def _snapshot(self, final: bool = False) -> None:
        t0 = time.perf_counter()
        self.state.attrs["updated"] = now()
        saved = self.state.attrs.get("journal_id"), self.state.attrs.get("journal_offset")
        if final:
            self.state.attrs["journal_id"] = ""
            self.state.attrs["journal_offset"] = 0
        try:
            replace_atomically(self.path, hdf5.encode(self.state), self._on_disk())
        except ArchiveWriteError:
            if final:  # the journal (still there) remains the newer part of the archive
                self.state.attrs["journal_id"], self.state.attrs["journal_offset"] = saved
            raise
        self._last = time.perf_counter()
        self._cost = self._last - t0
        self._snap = (self.state.attrs["updated"], count_points(self.state))

    def _on_disk(self) -> str:
        """What is on disk if the write in progress fails, and how to recover it."""
        name, jname = self.path.name, journal_path(self.path).name
        if self._snap is None:
            kept = (f"{name} is unchanged (nothing of this run was written)" if self._existed
                    else f"no {name} was written")
            return kept if self._journal is None else kept + f"; {jname} is incomplete"
        when, n = self._snap
        text = f"{name} holds the snapshot of {when} ({n} points)"
        if self._journal is None:
            return text
        n_all = count_points(self.state)
        return (f"{text} and {jname} every change before this one ({n_all} points in all); "
                f"free some space, then 'contband resume {self.path}' continues from them")

    # -- declaring what will be computed ----------------------------------------------
    def expect(self, function, kwargs: dict[str, Any], name: str | None = None) -> None:
        """Record how a branch is computed (``function(**kwargs)``), for a resume.

        Without ``name`` the call belongs to the next branch the tracer starts.
        """
        call = try_encode_call(function, kwargs)
        if name is None:
            self._pending_call = call
        else:
            self._calls[check_name(name)] = call

    def plan_resume(self, name: str, restart: Callable[[BranchRecord, Branch], Any]) -> None:
        """Continue the stored branch ``name`` when the tracer starts it next.

        ``restart(record, branch)`` (:func:`contband.io.resume.resume_state`) returns where
        the tracer goes on from (an object with the stored ``points`` up to the restart
        point), or None to compute the branch again from its start.
        """
        self._resume[name] = (self.state.branches[name], restart)

    # -- the tracer's sink protocol ------------------------------------------------------
    def on_start(self, branch: Branch):
        """A branch starts: journal its settings; return where to resume it, if planned."""
        name = check_name(branch.name)
        self._streamed.add(name)
        if name in self._resume:
            rec, restart = self._resume.pop(name)
            state = restart(rec, branch)
            if state is not None:  # the points after the restart point are computed again
                self._record({"t": "rewind", "b": name, "n": len(state.points)})
                return state
        if name not in self._calls and self._pending_call is not None:
            self._calls[name], self._pending_call = self._pending_call, None
        call, why = self._calls.get(name, (None, "not computed by a stored call"))
        attrs = branch_attrs(branch)
        attrs.update(status=Status.RUNNING.name, message=Status.RUNNING.value,
                     success=False, call=call, resumable=why or "yes",
                     first_index=len(branch.points), contband_version=version())
        self._record({"t": "start", "b": name, "attrs": attrs})
        for p in branch.points:  # points put before the computed ones (linear limit)
            self._record({"t": "point", "b": name, "p": point_record(p)})
        return None

    def on_point(self, branch: Branch, point: Point) -> None:
        """A point was computed: journal it."""
        self._record({"t": "point", "b": branch.name, "p": point_record(point)})

    def on_rewind(self, branch: Branch) -> None:
        """The tracer dropped its last points: keep the first ``len(branch.points)``."""
        self._record({"t": "rewind", "b": branch.name, "n": len(branch.points)})

    def on_end(self, branch: Branch) -> None:
        """The tracer finished a branch: journal its status."""
        self._record({"t": "end", "b": branch.name,
                      "attrs": {"status": branch.status.name, "message": branch.message,
                                "success": bool(branch.success)}})

    # -- whole branches and surfaces ---------------------------------------------------
    def add_branch(self, branch: Branch, surface: str | None = None) -> None:
        """Store a whole computed branch (replacing one of the same name)."""
        attrs, points = self._whole(branch)
        self._record({"t": "branch", "b": branch.name, "s": surface, "attrs": attrs,
                      "points": points})

    def _whole(self, branch: Branch) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        """The attributes and point records of a whole branch, as stored."""
        rec = branch_record(branch)
        attrs = dict(rec.attrs)
        call, why = self._calls.get(branch.name, (None, "not computed by a stored call"))
        attrs.update(call=call, resumable=why or "yes", first_index=0,
                     contband_version=version())
        return attrs, rec.points

    def surface(self, name: str, tasks: Sequence, *, parameter: str = "",
                values: Sequence[float] | None = None,
                settings: dict[str, Any] | None = None,
                index: Branch | None = None) -> Callable[[int, Any, Any], None]:
        """Declare a surface of ``tasks``; return the ``on_result`` for ``run_tasks``.

        Each task must return a :class:`Branch` (stored under the task's name in
        ``/surfaces/<name>/branches``) and its call is stored, so that ``contband
        resume`` can compute the tasks that did not finish (or failed, or were
        interrupted: their finished points are kept meanwhile). ``values`` are the
        tasks' values of ``parameter``; ``settings`` any JSON-able description.

        ``index`` (:meth:`contband.analyses.surface.Surface.index_branch`) is the index
        branch of a surface of backbones: it is written as ``/branches/<index name>``
        once every task has ended, with each backbone's status, here and by a resume
        alike (a failed task then gets an empty branch that says why), so that
        ``Surface.from_tables(load(path))`` reads the surface.
        """
        check_name(name, "surface")
        values = list(values) if values is not None else [math.nan] * len(tasks)
        if len(values) != len(tasks):
            raise ParameterError(f"surface {name}: {len(tasks)} tasks but {len(values)} "
                                 f"values")
        if name in self.state.surfaces:  # resuming: keep what is done
            return self._surface_callback(name)
        entries = []
        for t, v in zip(tasks, values):
            call, why = try_encode_call(t.function, dict(t.kwargs))
            entries.append({"name": check_name(t.name, "task"), "value": float(v),
                            "status": "pending", "message": why, "attempts": 0,
                            "call": call})
        settings = dict(settings or {})
        if index is not None:
            settings["index"] = {"name": index.name, "settings": _index_settings(index, name)}
        self._record({"t": "surface", "s": name, "parameter": parameter,
                      "attrs": {"settings": settings}, "tasks": entries})
        return self._surface_callback(name)

    def _surface_callback(self, name: str):
        from contband._core import interrupts

        def on_result(index: int, task, result) -> None:
            with interrupts.deferred():  # the branch and its task's status, or neither
                _store(task, result)

        def _store(task, result) -> None:
            sur = self.state.surfaces[name]
            entry = sur.task(task.name)
            indexed = "index" in sur.attrs.get("settings", {})
            attempts = int(entry.get("attempts", 0))
            stored = None  # the branch, in the task's record: both are written or neither
            if isinstance(result, Branch) and result.status is Status.STOPPED_BY_USER:
                result.name = task.name  # interrupted: kept, computed again by a resume
                stored = result
                fields = {"status": "pending", "message": f"interrupted after "
                          f"{len(result)} points; contband resume computes it"}
            elif isinstance(result, Branch):
                result.name = task.name
                stored = result
                fields = {"status": "done", "message": result.message,
                          "attempts": attempts + int(getattr(result, "attempts", 1))}
            else:
                error = getattr(result, "error", None) or (
                    f"the task returned a {type(result).__name__}, not a Branch")
                fields = {"status": "failed", "message": error,
                          "attempts": attempts + int(getattr(result, "attempts", 1))}
                if indexed:
                    stored = failed_branch(task.name, entry.get("value"), error)
            rec = {"t": "task", "s": name, "name": task.name, "fields": fields}
            if stored is not None:
                attrs, points = self._whole(stored)
                rec["branch"] = {"attrs": attrs, "points": points}
            self._record(rec)
            if indexed and all(t["status"] in ("done", "failed") for t in sur.tasks):
                self._write_index(name)
        return on_result

    def _write_index(self, name: str) -> None:
        """The index branch of surface ``name``: its template with every task's status."""
        sur = self.state.surfaces[name]
        spec = sur.attrs["settings"]["index"]
        settings = json.loads(hdf5.dumps(spec["settings"]))  # as a resume reads it back
        meta = settings["surface"]
        names = meta["branches"]
        recs = [sur.branches.get(n) for n in names]
        meta["status"] = [r.status if r is not None else Status.RUNNING.name for r in recs]
        meta["refusals"] = {
            f"{v:.12g}": r.attrs.get("settings", {}).get("refusal", r.status)
            for v, r in zip(meta["velocities"], recs) if r is not None and not r.points}
        index = Branch(name=spec["name"], status=Status.REACHED_END)
        index.settings.update(settings)
        self.add_branch(index)

    # -- ending -----------------------------------------------------------------------------
    # -- ending -----------------------------------------------------------------------------
    @property
    def written(self) -> bool:
        """True once this writer has changed the file."""
        return self._journal is not None

    def close(self, branches: Sequence[Branch] = ()) -> None:
        """Write the final file and delete the journal.

        ``branches`` are the finished :class:`Branch` objects: the ones streamed
        through the sink get their final settings (the analysis adds some after the
        tracer returns); the others are stored whole.
        """
        from contband._core import interrupts

        try:
            with interrupts.deferred():  # a signal now waits for the file to be complete
                for br in branches:
                    if br.name in self._streamed:  # points are in the journal already
                        self._record({"t": "end", "b": br.name, "attrs": branch_attrs(br)})
                    else:
                        self.add_branch(br)
                if self._journal is None:
                    return  # nothing was computed: an existing file stays as it was
                self._snapshot(final=True)
                drop_journal(self.path)
        finally:
            self._release()

