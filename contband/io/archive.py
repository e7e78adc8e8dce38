"""Crash-safe archives: a writer that streams points, readers, checks, and resume.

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
``journal_offset``); :func:`read` and :func:`load` add the journal's newer records, so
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

import dataclasses
import datetime
import enum
import importlib
import json
import logging
import math
import os
import platform
import socket
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from contband._core.errors import (
    ArchiveError,
    ArchiveFormatError,
    ArchiveWriteError,
    ParameterError,
)
from contband._core.status import Status
from contband.continuation.branch import Branch, Point
from contband.io import hdf5, journal
from contband.io.files import EXTENSIONS as EXTENSIONS  # noqa: F401 - re-exported
from contband.io.files import (
    Lock,
    as_path,
    check_archive,
    check_space,
    check_writable,
    clean_temporaries,
    drop_journal,
    lock_holder,
    write_error,
)
from contband.io.files import check_output as check_output
from contband.io.files import journal_path as journal_path
from contband.io.files import lock_path as lock_path  # noqa: F401 - re-exported
from contband.io.files import replace_atomically as replace_atomically
from contband.io.records import (
    ArchiveState,
    BranchRecord,
    SurfaceRecord,
    branch_attrs,
    branch_record,
    check_name,
    columns,
    point_record,
    record_branch,
    stacked,
)

log = logging.getLogger("contband")

def _version() -> str:
    from contband import __version__
    return __version__


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def provenance(command: Sequence[str] | None = None) -> dict[str, Any]:
    """Root attributes saying what wrote the file: version, command line, date, host."""
    argv = list(sys.argv if command is None else command)
    if argv and os.path.basename(argv[0]) in ("contband", "__main__.py"):
        argv[0] = "contband"
    return {"contband_version": _version(), "created": _now(), "command": argv,
            "host": socket.gethostname(), "python": platform.python_version()}


# -- calls: how a branch is computed again --------------------------------------------
def _qualname(obj) -> str:
    mod, qn = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not mod or not qn or "<" in qn:
        raise ArchiveError(f"{obj!r} is not a module-level object")
    return f"{mod}:{qn}"


def _resolve(text: str):
    mod, _, qn = text.partition(":")
    try:
        obj = importlib.import_module(mod)
    except ImportError as exc:
        raise ArchiveError(f"cannot import {text}: {exc}; put its module on PYTHONPATH") \
            from None
    for part in qn.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ArchiveError(f"cannot import {text}: module {mod} has no {qn}") from None
    return obj


def encode_value(v):
    """A JSON form of ``v`` from which :func:`decode_value` rebuilds it exactly."""
    from contband.systems._base import System

    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, float, np.integer, np.floating)):
        return v.item() if isinstance(v, np.generic) else v
    if isinstance(v, tuple):
        return {"__tuple__": [encode_value(x) for x in v]}
    if isinstance(v, list):
        return [encode_value(x) for x in v]
    if isinstance(v, dict):
        return {"__dict__": {str(k): encode_value(x) for k, x in v.items()}}
    if isinstance(v, np.ndarray):
        return {"__array__": encode_value(v.tolist()), "dtype": v.dtype.str}
    if isinstance(v, System):
        fn, args = v.__reduce__()
        return {"__reduce__": _qualname(fn), "args": [encode_value(a) for a in args]}
    if isinstance(v, type):
        return {"__type__": _qualname(v)}
    if isinstance(v, enum.Enum):
        return {"__enum__": _qualname(type(v)), "name": v.name}
    if dataclasses.is_dataclass(v):
        return {"__dataclass__": _qualname(type(v)),
                "fields": {f.name: encode_value(getattr(v, f.name))
                           for f in dataclasses.fields(v) if f.init}}
    if callable(v):
        name = _qualname(v)
        if _resolve(name) is not v:
            raise ArchiveError(f"{v!r} cannot be found again by its name {name}")
        return {"__function__": name}
    raise ArchiveError(f"cannot store a {type(v).__name__} ({v!r:.60}) in an archive")


def decode_value(v):
    """Inverse of :func:`encode_value` (imports the classes it names)."""
    if isinstance(v, list):
        return [decode_value(x) for x in v]
    if not isinstance(v, dict):
        return v
    if "__tuple__" in v:
        return tuple(decode_value(x) for x in v["__tuple__"])
    if "__dict__" in v:
        return {k: decode_value(x) for k, x in v["__dict__"].items()}
    if "__array__" in v:
        return np.array(decode_value(v["__array__"]), dtype=np.dtype(v["dtype"]))
    if "__reduce__" in v:
        return _resolve(v["__reduce__"])(*[decode_value(a) for a in v["args"]])
    if "__type__" in v:
        return _resolve(v["__type__"])
    if "__enum__" in v:
        return _resolve(v["__enum__"])[v["name"]]
    if "__dataclass__" in v:
        return _resolve(v["__dataclass__"])(**{k: decode_value(x)
                                               for k, x in v["fields"].items()})
    if "__function__" in v:
        return _resolve(v["__function__"])
    raise ArchiveFormatError(f"unknown stored value {v!r:.80}")


#: Keyword arguments never stored with a call (presentation and output, not results).
NOT_STORED = ("progress", "sink")


def encode_call(function, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``{"function": "module:qualname", "kwargs": {...}}`` for a resume."""
    kw = {k: v for k, v in kwargs.items() if k not in NOT_STORED}
    return {"function": _qualname(function),
            "kwargs": {k: encode_value(v) for k, v in kw.items()}}


def try_encode_call(function, kwargs) -> tuple[dict | None, str]:
    """:func:`encode_call`, or ``(None, why)`` when the call cannot be stored."""
    try:
        return encode_call(function, kwargs), ""
    except ArchiveError as exc:
        return None, str(exc)


def decode_call(call: dict[str, Any], what: str) -> tuple[Callable, dict[str, Any]]:
    """The function and keyword arguments of a stored call; one line if impossible."""
    try:
        fn = _resolve(call["function"])
        kwargs = {k: decode_value(v) for k, v in call["kwargs"].items()}
    except ArchiveError as exc:
        raise ArchiveError(f"cannot resume {what}: {exc}") from None
    except (KeyError, TypeError) as exc:
        raise ArchiveFormatError(f"cannot resume {what}: its stored call is malformed "
                                 f"({exc})") from None
    return fn, kwargs


# -- replaying changes ----------------------------------------------------------------
def _container(state: ArchiveState, surface: str | None) -> dict[str, BranchRecord]:
    return state.branches if surface is None else state.surfaces[surface].branches


def apply(state: ArchiveState, rec: dict[str, Any]) -> None:
    """Apply one journal record to ``state`` (the writer and the readers share this)."""
    t = rec["t"]
    if t == "meta":
        state.attrs.update(rec["attrs"])
    elif t == "start":
        _container(state, rec.get("s"))[rec["b"]] = BranchRecord(rec["b"], dict(rec["attrs"]))
    elif t == "point":
        _container(state, rec.get("s"))[rec["b"]].points.append(rec["p"])
    elif t == "rewind":
        br = _container(state, rec.get("s"))[rec["b"]]
        del br.points[rec["n"]:]
    elif t == "end":
        _container(state, rec.get("s"))[rec["b"]].attrs.update(rec["attrs"])
    elif t == "branch":
        _container(state, rec.get("s"))[rec["b"]] = BranchRecord(rec["b"], dict(rec["attrs"]),
                                                                 list(rec["points"]))
    elif t == "surface":
        state.surfaces[rec["s"]] = SurfaceRecord(rec["s"], rec["parameter"], dict(rec["attrs"]),
                                                 [dict(x) for x in rec["tasks"]])
    elif t == "task":  # a task's status, with its branch in the same record (atomic)
        sur = state.surfaces[rec["s"]]
        sur.task(rec["name"]).update(rec["fields"])
        if rec.get("branch") is not None:
            br = rec["branch"]
            sur.branches[rec["name"]] = BranchRecord(rec["name"], dict(br["attrs"]),
                                                     list(br["points"]))
    elif t != "journal":
        raise ArchiveFormatError(f"unknown journal record type {t!r}")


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


def _count_points(state: ArchiveState) -> int:
    n = sum(len(b.points) for b in state.branches.values())
    return n + sum(len(b.points) for s in state.surfaces.values() for b in s.branches.values())


def _state_of(path) -> tuple[ArchiveState, int]:
    """The archive's state with the journal's newer records; also their count."""
    state = hdf5.decode(path)
    jp = journal_path(path)
    jid = state.attrs.get("journal_id", "")
    if not jid or not jp.exists():
        return state, 0
    first = next(journal.records(jp), None)
    if first is None or first[1].get("t") != "journal" or first[1].get("id") != jid:
        log.warning("%s does not belong to %s; ignored", jp, path)
        return state, 0
    n = 0
    try:
        start = int(state.attrs.get("journal_offset", 0))
    except (TypeError, ValueError):
        raise ArchiveFormatError(f"{path}: journal_offset "
                                 f"{state.attrs.get('journal_offset')!r} is not an "
                                 "integer") from None
    for _, rec in journal.records(jp, start):
        try:
            apply(state, rec)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            log.warning("%s: record %d does not fit the archive (%s: %s); the %d "
                        "records before it are kept", jp, n + 1, type(exc).__name__, exc, n)
            break
        n += 1
    return state, n


# -- reading ----------------------------------------------------------------------------
@dataclass
class BranchTable:
    """A branch read back from an archive: columns, labels and settings.

    ``columns`` has one array per scalar result (``F``, ``amplitude``, ``harmonics``,
    ``epsilon2``, ...) and the state (``lam``, ``s``, ``ds``, ``iterations``,
    ``det_sign``); ``coefficients`` is ``(n, 2 H_max + 1, n_dof)``, zero-padded.
    """

    name: str
    columns: dict[str, np.ndarray]
    labels: list[str]
    attrs: dict[str, Any] = field(default_factory=dict)
    coefficients: np.ndarray | None = None
    multipliers: np.ndarray | None = None
    record: BranchRecord | None = field(default=None, repr=False)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def settings(self) -> dict[str, Any]:
        """Solver, system and analysis settings stored with the branch."""
        return dict(self.attrs.get("settings", {}))

    @property
    def parameters(self) -> dict[str, Any]:
        """Model parameters stored with the branch."""
        return dict(self.attrs.get("parameters", {}))

    @property
    def status(self) -> str:
        """Status name: ``REACHED_END``, ..., ``RUNNING`` (interrupted or still running)."""
        return str(self.attrs.get("status", "RUNNING"))

    @property
    def success(self) -> bool:
        """True when the requested range was covered."""
        return self.status == Status.REACHED_END.name

    def special(self, label: str | None = None) -> list[tuple[int, str]]:
        """Indices and labels of labelled points."""
        return [(i, lb) for i, lb in enumerate(self.labels)
                if lb and (label is None or lb == label)]

    def to_branch(self) -> Branch:
        """The stored points as a :class:`Branch` (no run-time context)."""
        if self.record is None or any(p["u"] is None for p in self.record.points):
            raise ArchiveFormatError(f"branch '{self.name}' has no stored states")
        return record_branch(self.record)


def table(rec: BranchRecord) -> BranchTable:
    """A :class:`BranchTable` of a record."""
    cols = columns(rec.points)
    cols["lam"] = np.array([p["lam"] for p in rec.points], dtype=float)
    cols["s"] = np.array([p["s"] for p in rec.points], dtype=float)
    return BranchTable(rec.name, cols, [p["label"] for p in rec.points], dict(rec.attrs),
                       stacked(rec.points, "coefficients"), stacked(rec.points, "multipliers"),
                       rec)


@dataclass
class SurfaceTable:
    """A surface read back: its tasks (in order) and the branches computed so far."""

    name: str
    parameter: str
    tasks: list[dict[str, Any]]
    branches: dict[str, BranchTable]
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def values(self) -> np.ndarray:
        """Parameter value of every task."""
        return np.array([t["value"] for t in self.tasks], dtype=float)

    def failed(self) -> list[dict[str, Any]]:
        """Tasks that failed."""
        return [t for t in self.tasks if t["status"] == "failed"]


@dataclass
class Archive:
    """Everything in an archive file (with its journal's newer records)."""

    path: Path
    attrs: dict[str, Any]
    branches: dict[str, BranchTable]
    surfaces: dict[str, SurfaceTable]
    modes: dict[str, Any] | None
    #: Journal records newer than the HDF5 snapshot that were added (0 after a clean run).
    recovered: int = 0
    #: Who is writing the file now (``'pid N'``), or None.
    writer: str | None = None

    @property
    def format_version(self) -> int:
        """The file's format version."""
        return int(self.attrs.get("format_version", hdf5.FORMAT_VERSION))


def read(path) -> Archive:
    """Read an archive, adding the journal's newer records (after a crash: every point).

    Raises
    ------
    ArchiveError, ArchiveFormatError
        One line: missing file, a directory, not HDF5, truncated, unknown or malformed
        ``format_version``, missing datasets, invalid JSON settings.
    """
    path = check_archive(path, "path")
    state, n = _state_of(path)
    surfaces = {k: SurfaceTable(k, s.parameter, s.tasks,
                                {b: table(r) for b, r in s.branches.items()}, s.attrs)
                for k, s in state.surfaces.items()}
    return Archive(Path(os.fspath(path)), state.attrs,
                   {k: table(r) for k, r in state.branches.items()}, surfaces, state.modes,
                   n, lock_holder(path))


def load(path) -> dict[str, BranchTable]:
    """Every branch of an archive, by name (surface branches as ``surface/task``).

    Symbolic links are followed; a damaged file, a directory or anything else that is no
    archive is refused with one line.

    Raises
    ------
    ArchiveFormatError
        If the file is not a contband archive of a known format version.
    """
    a = read(path)
    if not a.branches and not a.surfaces and a.modes is not None:
        raise ArchiveFormatError(f"{path} holds linear modes (contband modes --out), not "
                                 f"branches; read it with h5py (/modes)")
    out = dict(a.branches)
    for s in a.surfaces.values():
        for k, b in s.branches.items():
            out[f"{s.name}/{k}"] = b
    return out


# -- writing ----------------------------------------------------------------------------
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
            self._resume: dict[str, BranchRecord] = {}
            self._streamed: set[str] = set()
            self._pending_call: tuple[dict | None, str] | None = None
            self._last = self._cost = 0.0
            if resume:
                self.state, _ = _state_of(self.path)
                self.state.attrs["resumed"] = _now()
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
        self.state.attrs["updated"] = _now()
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
        self._snap = (self.state.attrs["updated"], _count_points(self.state))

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
        n_all = _count_points(self.state)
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

    def plan_resume(self, name: str) -> None:
        """Continue the stored branch ``name`` when the tracer starts it next."""
        self._resume[name] = self.state.branches[name]

    # -- the tracer's sink protocol ------------------------------------------------------
    def on_start(self, branch: Branch) -> ResumeState | None:
        """A branch starts: journal its settings; return where to resume it, if asked."""
        name = check_name(branch.name)
        self._streamed.add(name)
        if name in self._resume:
            from contband.io.resume import resume_state

            state = resume_state(self._resume.pop(name), branch)
            if state is not None:  # the points after the restart point are computed again
                self._record({"t": "rewind", "b": name, "n": len(state.points)})
                return state
        if name not in self._calls and self._pending_call is not None:
            self._calls[name], self._pending_call = self._pending_call, None
        call, why = self._calls.get(name, (None, "not computed by a stored call"))
        attrs = branch_attrs(branch)
        attrs.update(status=Status.RUNNING.name, message=Status.RUNNING.value,
                     success=False, call=call, resumable=why or "yes",
                     first_index=len(branch.points), contband_version=_version())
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
                     contband_version=_version())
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


def _check_coefficients(coefficients, branches) -> None:
    """One list of per-point arrays (or None) per branch, each of the branch's length."""
    from contband._core import checks

    if isinstance(coefficients, (str, bytes, dict, np.ndarray)) or not hasattr(
            coefficients, "__len__") or len(coefficients) != len(branches):
        raise ParameterError(f"coefficients must have one entry per branch "
                             f"({len(branches)}), got {checks.show(coefficients)}")
    for i, (c, br) in enumerate(zip(coefficients, branches)):
        if isinstance(c, (str, bytes, dict)) or not hasattr(c, "__len__") or len(c) not in (
                0, len(br)):
            raise ParameterError(f"coefficients[{i}] must hold one array (or None) per point "
                                 f"of branch '{br.name}' ({len(br)}), or nothing (the "
                                 f"branch's own), got {checks.show(c)}")
        for j, a in enumerate(c):
            if a is None:
                continue
            try:
                arr = np.asarray(a, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f"coefficients[{i}][{j}] must be an array of numbers, "
                                     f"got {checks.show(a)}") from None
            if arr.ndim != 2 or not np.all(np.isfinite(arr)):
                raise ParameterError(f"coefficients[{i}][{j}] must be a finite (2H + 1, "
                                     f"n_dof) array, got {checks.show(a)}")


def write(path, branches: Branch | list[Branch], coefficients: list | None = None,
          mode: str = "w", *, force: bool = False,
          command: Sequence[str] | None = None) -> None:
    """Write one or several branches to ``path`` (atomically; nothing changes on error).

    Parameters
    ----------
    branches
        A :class:`Branch` or a non-empty list of them with distinct names.
    coefficients
        Optional per-branch list of per-point coefficient arrays ``(2H + 1, n_dof)``
        (``None`` for a point without; an empty list for a branch: its own); by default
        ``point.data["_x"]`` (set by the analyses).
    mode
        ``"w"`` (replace the file) or ``"a"`` (add or replace branches of an archive).
    force
        Overwrite an existing file that is not a contband archive.
    """
    from contband._core import checks

    path = as_path(path, "path")
    if isinstance(branches, Branch):
        branches = [branches]
    if isinstance(branches, (str, bytes, dict)) or not hasattr(branches, "__iter__"):
        raise ParameterError(f"branches must be a Branch or a list of them, got "
                             f"{type(branches).__name__} {checks.show(branches, 40)}")
    branches = list(branches)
    for i, br in enumerate(branches):
        if not isinstance(br, Branch):
            what = (" (read from an archive: write the archive's file instead, or "
                    "to_branch() it)" if isinstance(br, BranchTable) else "")
            raise ParameterError(f"branches[{i}] must be a contband Branch, got "
                                 f"{type(br).__name__} {checks.show(br, 40)}{what}")
    if not isinstance(mode, str) or mode not in ("w", "a"):
        raise ParameterError(f"mode must be 'w' or 'a', got {checks.show(mode)}")
    force = checks.flag("force", force)
    if command is not None and (isinstance(command, str) or not hasattr(
            command, "__iter__") or not all(isinstance(c, str) for c in command)):
        raise ParameterError(f"command must be a list of strings (the command line), got "
                             f"{checks.show(command)}")
    if not branches:
        raise ParameterError("write() needs at least one branch")
    names = [check_name(b.name) for b in branches]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"branch names must differ; repeated: {', '.join(dup)}")
    if coefficients is not None:
        _check_coefficients(coefficients, branches)
    records = []
    for i, br in enumerate(branches):
        rec = branch_record(br)
        rec.attrs.update(call=None, first_index=0, contband_version=_version())
        if coefficients is not None:
            for p, c in zip(rec.points, coefficients[i]):
                p["coefficients"] = None if c is None else np.asarray(c)
        records.append(rec)
    p = check_output(path, force)
    lock = Lock(p)
    try:
        if mode == "a" and p.exists():
            state, _ = _state_of(p)
        else:
            state = ArchiveState(provenance(command))
        for rec in records:
            state.branches[rec.name] = rec
        state.attrs.update(updated=_now(), journal_id="", journal_offset=0)
        replace_atomically(p, hdf5.encode(state))
        drop_journal(p)  # of an earlier interrupted run: the file replaces it
    finally:
        lock.release()


def write_modes(path, columns: dict[str, np.ndarray], *, model: str, frequency_scale: float,
                parameters: dict[str, Any], force: bool = False) -> None:
    """Write a table of linear modes (``contband modes --out``) as ``/modes/<column>``."""
    p = check_output(path, force)
    state = ArchiveState(provenance())
    state.modes = {"columns": {k: np.asarray(v) for k, v in columns.items()},
                   "attrs": {"model": model, "frequency_scale": float(frequency_scale),
                             "parameters": json.dumps(parameters, default=float,
                                                      sort_keys=True)}}
    lock = Lock(p)
    try:
        replace_atomically(p, hdf5.encode(state))
        drop_journal(p)
    finally:
        lock.release()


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
