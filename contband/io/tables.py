"""Reading archives: branches as tables of columns, surfaces, the whole file."""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from contband._core.errors import ArchiveFormatError, ParameterError
from contband._core.status import Status
from contband.continuation.branch import Branch, ColumnError, Point
from contband.io import hdf5
from contband.io.files import check_archive, lock_holder
from contband.io.records import BranchRecord, columns, record_branch, record_point, stacked
from contband.io.replay import state_of


@dataclass
class BranchTable:
    """A branch read back from an archive: columns, labels, points and settings.

    It reads like the :class:`~contband.continuation.branch.Branch` it stores (see
    :mod:`contband.continuation.branch`): ``table["x"]`` and ``table.column("x")``,
    ``table.special(label)`` (``[(i, Point)]``), ``table.points``, ``table.labels``,
    ``point.coefficients`` and :func:`contband.time_history` of a point.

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

    def column(self, key: str) -> np.ndarray:
        """The column ``key`` (a stored result or a point field); ``table[key]`` is the same.

        Raises
        ------
        ColumnError
            If the branch has no such column (a ParameterError and a KeyError).
        """
        if key == "label":
            return np.array(self.labels)
        if not isinstance(key, str):
            raise ParameterError(f"a column is named by a string (e.g. 'amplitude'), got "
                                 f"{type(key).__name__} {key!r}; the points are "
                                 "table.points[i]")
        try:
            return self.columns[key]
        except KeyError:
            raise ColumnError(f"branch '{self.name}' has no column {key!r}; its columns: "
                              f"{', '.join(sorted(self.columns))}, label") from None

    def __getitem__(self, key: str) -> np.ndarray:
        """``table["amplitude"]``: :meth:`column`."""
        return self.column(key)

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def lam(self) -> np.ndarray:
        """Continuation parameter of every point."""
        return self.columns["lam"]

    @property
    def points(self) -> list[Point]:
        """The stored points as :class:`~contband.continuation.branch.Point` objects.

        ``data`` has the stored results, ``coefficients`` the Fourier state;
        ``u`` and ``tangent`` are None for a branch stored without its continuation
        states. Built on first use.
        """
        if "_points" not in self.__dict__:
            recs = self.record.points if self.record is not None else []
            self.__dict__["_points"] = [_point(r) for r in recs]
        return self.__dict__["_points"]

    @property
    def settings(self) -> dict[str, Any]:
        """Solver, system and analysis settings stored with the branch."""
        return dict(self.attrs.get("settings", {}))

    @property
    def parameters(self) -> dict[str, Any]:
        """Model parameters stored with the branch."""
        return dict(self.attrs.get("parameters", {}))

    @property
    def status(self) -> Status:
        """The :class:`~contband._core.status.Status` the branch was written with.

        ``RUNNING`` when it was interrupted or is still running. As the archive stores its
        name, it also equals that string (``table.status == "MAX_POINTS"``) and prints as
        it; ``table.status is Status.MAX_POINTS`` as for the :class:`Branch`.
        """
        return Status.named(self.attrs.get("status", "RUNNING"))

    @property
    def message(self) -> str:
        """Why the branch ended, in words (as :attr:`Branch.message` said when stored)."""
        return str(self.attrs.get("message", self.status.value
                                  if isinstance(self.status, Status) else self.status))

    @property
    def success(self) -> bool:
        """True when the requested range was covered."""
        return self.status is Status.REACHED_END

    def special(self, label: str | None = None) -> list[tuple[int, Point]]:
        """Indices and points carrying a label (all labels, or just ``label``).

        As :meth:`Branch.special`. (Before issue 20 this gave ``(i, label)``; the point
        still compares equal to, and prints as, its label, with a DeprecationWarning.)
        """
        pts = self.points
        if len(pts) != len(self.labels):  # a table built without its record
            pts = [Point(None, float(lam), None, label=lb)
                   for lam, lb in zip(self.columns.get("lam", [np.nan] * len(self)),
                                      self.labels)]
        return [(i, _SpecialPoint(**{f.name: getattr(p, f.name)
                                     for f in dataclasses.fields(Point)}))
                for i, p in enumerate(pts) if p.label and (label is None or p.label == label)]

    def to_branch(self) -> Branch:
        """The stored points as a :class:`Branch` (no run-time context)."""
        if self.record is None or any(p["u"] is None for p in self.record.points):
            raise ArchiveFormatError(f"branch '{self.name}' has no stored states")
        return record_branch(self.record)


@dataclass(eq=False, repr=False)
class _SpecialPoint(Point):
    """A point of :meth:`BranchTable.special` that still reads as its label.

    ``special()`` of a table gave ``(i, label)`` before it gave ``(i, Point)`` as
    :meth:`Branch.special` does: comparing the point with a string, formatting it or
    hashing it uses its label, with a DeprecationWarning, so old code keeps working.
    """

    def _old(self) -> None:
        warnings.warn("BranchTable.special() gives (i, Point) as Branch.special() does; "
                      "use point.label for the label", DeprecationWarning, stacklevel=3)

    def __eq__(self, other):
        if isinstance(other, str):
            self._old()
            return self.label == other
        return self is other

    def __hash__(self) -> int:
        return hash(self.label)

    def __str__(self) -> str:
        self._old()
        return self.label

    def __format__(self, spec: str) -> str:
        self._old()
        return format(self.label, spec)


def _point(rec: dict[str, Any]) -> Point:
    """A point of a record; ``u`` and ``tangent`` None when they were not stored."""
    if rec["u"] is not None and rec["tangent"] is not None:
        return record_point(rec)
    p = record_point({**rec, "u": (), "tangent": ()})
    p.u = None if rec["u"] is None else np.array(rec["u"], dtype=float)
    p.tangent = None if rec["tangent"] is None else np.array(rec["tangent"], dtype=float)
    return p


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
    state, n = state_of(path)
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

