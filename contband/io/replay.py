"""The archive's state: its HDF5 snapshot with the journal's newer records applied.

:func:`apply` applies one journal record (the writer and the readers share it);
:func:`state_of` reads a file's state after a crash as well as after a clean run.
"""

from __future__ import annotations

import logging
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


def state_of(path) -> tuple[ArchiveState, int]:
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

