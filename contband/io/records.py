"""The in-memory model of an archive: what the journal records and the HDF5 file stores.

An :class:`ArchiveState` holds root attributes, branches and surfaces. A branch is a
:class:`BranchRecord`: attributes (status, settings, the call that computes it) and its
points, each a plain dict (:func:`point_record`) with the continuation state
(``lam, s, ds, iterations, det_sign, label``), the scalar results (``data``) and the
arrays ``u``, ``tangent``, ``coefficients`` and ``multipliers``. The same dicts are
written to the journal, to the HDF5 file, and turned back into
:class:`~contband.continuation.branch.Point` objects for a resume, so the three agree
by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.continuation.branch import Branch, Point

#: Arrays of a point record and the ``point.data`` keys they come from.
ARRAYS = {"u": None, "tangent": None, "coefficients": "_x", "multipliers": "_multipliers",
          "control": "_control"}
#: Scalar fields of the continuation state (besides ``data``).
STATE = ("lam", "s", "ds", "iterations", "det_sign", "label")


def check_name(name: str, what: str = "branch") -> str:
    """A branch, surface or task name usable as an HDF5 group name."""
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise ParameterError(f"{what} names must be non-empty strings without '/', "
                             f"got {name!r}")
    return name


def _scalar(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, (complex, np.complexfloating)):
        return complex(v)
    return None


def point_record(p: Point) -> dict[str, Any]:
    """The archived form of a point: state, scalar results and arrays (copies)."""
    data = {}
    for k, v in p.data.items():
        if k.startswith("_"):
            continue
        s = _scalar(v)
        if s is not None:
            data[k] = s
    rec: dict[str, Any] = {"lam": float(p.lam), "s": float(p.s), "ds": float(p.ds),
                           "iterations": int(p.iterations), "det_sign": int(p.det_sign),
                           "label": str(p.label or ""), "data": data}
    # a finished branch may be archived without its continuation states (no resume)
    rec["u"] = None if p.u is None else np.array(p.u, dtype=float)
    rec["tangent"] = None if p.tangent is None else np.array(p.tangent, dtype=float)
    for key, src in ARRAYS.items():
        if src is not None:
            v = p.data.get(src)
            rec[key] = None if v is None else np.array(v)
    return rec


def record_point(rec: dict[str, Any]) -> Point:
    """A :class:`Point` rebuilt from its record (``data`` gets ``_x``/``_multipliers``)."""
    data = {k: v for k, v in rec["data"].items()
            if not (isinstance(v, float) and math.isnan(v) and k != "epsilon2")}
    for key, src in ARRAYS.items():
        if src is not None and rec.get(key) is not None:
            data[src] = np.array(rec[key])
    return Point(np.array(rec["u"], dtype=float), float(rec["lam"]),
                 np.array(rec["tangent"], dtype=float), float(rec["s"]),
                 int(rec["iterations"]), float(rec["ds"]), int(rec["det_sign"]),
                 str(rec["label"]), data)


@dataclass
class BranchRecord:
    """A branch as archived: attributes and point records."""

    name: str
    attrs: dict[str, Any] = field(default_factory=dict)
    points: list[dict[str, Any]] = field(default_factory=list)

    @property
    def status(self) -> str:
        """Status name (``RUNNING`` while not ended)."""
        return str(self.attrs.get("status", Status.RUNNING.name))


def branch_attrs(branch: Branch) -> dict[str, Any]:
    """Attributes of a finished (or interrupted) :class:`Branch`."""
    sysmeta = branch.settings.get("system", {})
    return {"status": branch.status.name, "message": branch.message,
            "success": bool(branch.success), "settings": dict(branch.settings),
            "model": sysmeta.get("model", ""), "model_class": sysmeta.get("class", ""),
            "parameters": dict(sysmeta.get("parameters", {})),
            "analysis": branch.settings.get("analysis", "")}


def branch_record(branch: Branch) -> BranchRecord:
    """The archived form of a whole :class:`Branch`."""
    check_name(branch.name)
    return BranchRecord(branch.name, branch_attrs(branch),
                        [point_record(p) for p in branch.points])


def record_branch(rec: BranchRecord) -> Branch:
    """A :class:`Branch` rebuilt from its record (no run-time context)."""
    status = Status[rec.status] if rec.status in Status.__members__ else Status.RUNNING
    return Branch([record_point(p) for p in rec.points], status, rec.name,
                  dict(rec.attrs.get("settings", {})))


@dataclass
class SurfaceRecord:
    """Branches computed as independent tasks, indexed by a parameter value.

    ``tasks`` lists every task in order: ``name``, ``value`` (of ``parameter``),
    ``status`` (``pending``, ``done`` or ``failed``), ``message``, ``attempts`` and
    ``call`` (how to compute it again; ``None`` if it cannot be stored).
    """

    name: str
    parameter: str = ""
    attrs: dict[str, Any] = field(default_factory=dict)
    tasks: list[dict[str, Any]] = field(default_factory=list)
    branches: dict[str, BranchRecord] = field(default_factory=dict)

    def task(self, name: str) -> dict[str, Any]:
        """The task entry called ``name``."""
        for t in self.tasks:
            if t["name"] == name:
                return t
        raise KeyError(name)


@dataclass
class ArchiveState:
    """Everything an archive holds."""

    attrs: dict[str, Any] = field(default_factory=dict)
    branches: dict[str, BranchRecord] = field(default_factory=dict)
    surfaces: dict[str, SurfaceRecord] = field(default_factory=dict)
    modes: dict[str, Any] | None = None


#: Integer columns (missing values are -1).
INT_COLUMNS = {"harmonics", "iterations", "det_sign"}
#: Point-state fields stored as columns next to the results.
STATE_COLUMNS = ("ds", "iterations", "det_sign")


def columns(points: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Per-point columns: every scalar result (NaN where a point lacks it) and the state."""
    keys: list[str] = []
    for p in points:
        for k in p["data"]:
            if k not in keys:
                keys.append(k)
    out: dict[str, np.ndarray] = {}
    for k in keys:
        vals = [p["data"].get(k, math.nan) for p in points]
        if k in INT_COLUMNS:
            out[k] = np.array([-1 if isinstance(v, float) and math.isnan(v) else v
                               for v in vals], dtype=np.int64)
        elif any(isinstance(v, complex) for v in vals):
            out[k] = np.array(vals, dtype=complex)
        else:
            out[k] = np.array(vals, dtype=float)
    for k in STATE_COLUMNS:
        out[k] = np.array([p[k] for p in points], dtype=float if k == "ds" else np.int64)
    return out


def stacked(points: list[dict[str, Any]], key: str) -> np.ndarray | None:
    """The array ``key`` of every point, zero-padded (NaN for multipliers); None if absent."""
    arrays = [None if p.get(key) is None else np.asarray(p[key]) for p in points]
    present = [a for a in arrays if a is not None]
    if not present:
        return None
    complex_ = key == "multipliers"
    shape = [max(a.shape[d] for a in present) for d in range(present[0].ndim)]
    out = np.full([len(arrays)] + shape, np.nan if complex_ else 0.0,
                  dtype=complex if complex_ else float)
    for i, a in enumerate(arrays):
        if a is not None:
            out[(i,) + tuple(slice(0, n) for n in a.shape)] = a
    return out
