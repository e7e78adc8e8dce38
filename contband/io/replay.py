"""The archive's state: its HDF5 snapshot with the journal's newer records applied.

:func:`apply` applies one journal record (the writer and the readers share it);
:func:`state_of` reads a file's state after a crash as well as after a clean run.
"""

from __future__ import annotations

import logging
import os
import time
from typing import Any

from contband._core.errors import ArchiveFormatError
from contband.io import hdf5, journal
from contband.io.files import journal_path
from contband.io.records import ArchiveState, BranchRecord, SurfaceRecord

log = logging.getLogger("contband")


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



def count_points(state: ArchiveState) -> int:
    """Points of every branch, the surfaces' included."""
    n = sum(len(b.points) for b in state.branches.values())
    return n + sum(len(b.points) for s in state.surfaces.values() for b in s.branches.values())


#: Reads of the snapshot and its journal before a journal that does not belong to the
#: snapshot is ignored. A writer that starts a journal (a run's first change, a resume
#: folding the old journal in) replaces the snapshot, then truncates the journal and
#: writes the new id: a reader in between sees a snapshot and a journal of two
#: generations, and reads both again.
READ_ATTEMPTS = 6


def _pause(attempt: int) -> None:
    """Wait before read ``attempt + 2`` (the writer finishes its swap; 0.01 s doubling)."""
    time.sleep(0.01 * 2 ** attempt)


def state_of(path) -> tuple[ArchiveState, int]:
    """The archive's state with the journal's newer records; also their count.

    Consistent while a writer works on the file: a snapshot and a journal caught in the
    middle of a swap (ids that do not match, or a journal swapped or deleted while it was
    read) are read again, up to :data:`READ_ATTEMPTS` times; only a journal that still
    does not match then is ignored, with a warning.
    """
    jp = journal_path(path)
    for attempt in range(READ_ATTEMPTS):
        if attempt:
            _pause(attempt - 1)
        read = _read(path, jp)
        if read is not None:
            state, n, misfit = read
            if misfit:
                log.warning(misfit)
            return state, n
    log.warning("%s does not belong to %s; ignored", jp, path)
    return hdf5.decode(path), 0


def _identity(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def _journal_id(jp) -> str | None:
    """The id in the journal's header record (None: no journal, or no header)."""
    first = next(journal.records(jp), None)
    if first is None or first[1].get("t") != "journal":
        return None
    return first[1].get("id")


def _read(path, jp):
    """``(state, records applied, warning or "")``, or None when caught in a swap."""
    before = _identity(path)
    state = hdf5.decode(path)
    jid = state.attrs.get("journal_id", "")
    if not jid:
        return state, 0, ""
    if not jp.exists():  # copied alone, or the final snapshot came meanwhile
        return (state, 0, "") if _identity(path) == before else None
    if _journal_id(jp) != jid:  # another generation's, or truncated and not begun yet
        return None
    try:
        start = int(state.attrs.get("journal_offset", 0))
    except (TypeError, ValueError):
        raise ArchiveFormatError(f"{path}: journal_offset "
                                 f"{state.attrs.get('journal_offset')!r} is not an "
                                 "integer") from None
    n, misfit = 0, ""
    for _, rec in journal.records(jp, start):
        try:
            apply(state, rec)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            misfit = (f"{jp}: record {n + 1} does not fit the archive "
                      f"({type(exc).__name__}: {exc}); the {n} records before it are kept")
            break
        n += 1
    if _journal_id(jp) != jid:  # truncated for a new journal while it was read
        return None
    return state, n, misfit
