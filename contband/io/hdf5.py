"""HDF5 archives of branches; the only module that imports h5py.

Layout (``format_version = 1``)::

    /                            attrs: format_version, contband_version, created
    /branches/<name>/            attrs: status, message, success, model, settings (JSON)
        amplitude, frequency, harmonics, epsilon2        1-D, one entry per point
        F, velocity                                      (string models)
        lam, s, iterations, omega, xi, damping_ratio, amplitude_span, ...
        label                                            '' or LP/BP/PD/NS/UZ/EP per point
        location_converged, location_error               labelled points: 1/0 and the final
                                                         bracket over the step (NaN elsewhere)
        stable, n_unstable, max_multiplier, multipliers  (with stability=True; multipliers
                                                          complex, NaN-padded)
        coefficients                                     (n_points, 2 H_max + 1, n_dof),
                                                         zero-padded (exact for Fourier series)

``settings["issues"]`` lists what the events could not do (failed evaluations,
points that could not be located, or only imprecisely), see ``Branch.issues``.
``frequency`` is angular (:math:`|\\omega|`), in model time units; ``F`` and ``velocity``
are the paper's non-dimensional frequency and speed. An interrupted run returns its
branch with every finished point (``Status.STOPPED_BY_USER``) and the CLI writes it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

import h5py
import numpy as np

from contband._core.errors import ArchiveFormatError, ParameterError
from contband.continuation.branch import Branch

FORMAT_VERSION = 1
#: Columns always present, in this order.
REQUIRED = ("amplitude", "frequency", "harmonics", "epsilon2")


def _version() -> str:
    from contband import __version__
    return __version__


def _json(obj: Any) -> str:
    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return str(o)
    return json.dumps(obj, default=default, sort_keys=True)


def branch_columns(branch: Branch) -> dict[str, np.ndarray]:
    """Per-point columns of a branch (every numeric ``point.data`` key plus bookkeeping)."""
    keys: list[str] = list(REQUIRED)
    for p in branch.points:
        for k, v in p.data.items():
            if k not in keys and isinstance(v, (int, float, np.number, bool)):
                keys.append(k)
    cols = {k: np.array([float(p.data.get(k, math.nan)) for p in branch.points]) for k in keys}
    cols["harmonics"] = cols["harmonics"].astype(np.int64) if branch.points else cols["harmonics"]
    cols["lam"] = np.array([p.lam for p in branch.points], dtype=float)
    cols["s"] = np.array([p.s for p in branch.points], dtype=float)
    cols["iterations"] = np.array([p.iterations for p in branch.points], dtype=np.int64)
    cols["det_sign"] = np.array([p.det_sign for p in branch.points], dtype=np.int64)
    return cols


def write(path, branches: Branch | list[Branch], coefficients: list | None = None,
          mode: str = "w") -> None:
    """Write one or several branches to ``path``.

    Parameters
    ----------
    branches
        A :class:`Branch` or a list of them (names must differ).
    coefficients
        Optional per-branch list of per-point coefficient arrays ``(2H + 1, n_dof)``;
        by default taken from ``point.data["_x"]`` (set by the analyses) when present.
    mode
        ``"w"`` (replace the file) or ``"a"`` (add branches).
    """
    if isinstance(branches, Branch):
        branches = [branches]
    with h5py.File(path, mode) as f:
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["contband_version"] = _version()
        f.attrs["created"] = datetime.now(timezone.utc).isoformat()
        grp = f.require_group("branches")
        for i, br in enumerate(branches):
            if not br.name or "/" in br.name:
                raise ParameterError(f"branch names must be non-empty without '/', got "
                                     f"{br.name!r}")
            if br.name in grp:
                del grp[br.name]
            g = grp.create_group(br.name)
            for k, v in branch_columns(br).items():
                g.create_dataset(k, data=v)
            g.create_dataset("label", data=[p.label for p in br.points],
                             dtype=h5py.string_dtype())
            coeffs = coefficients[i] if coefficients else [p.data.get("_x") for p in br.points]
            if coeffs and all(c is not None for c in coeffs):
                rows = max(c.shape[0] for c in coeffs)
                arr = np.zeros((len(coeffs), rows, coeffs[0].shape[1]))
                for j, c in enumerate(coeffs):
                    arr[j, : c.shape[0]] = c
                g.create_dataset("coefficients", data=arr, compression="gzip")
            mults = [p.data.get("_multipliers") for p in br.points]
            if any(m is not None for m in mults):
                width = max(len(m) for m in mults if m is not None)
                arr = np.full((len(mults), width), np.nan + 0j)
                for j, m in enumerate(mults):
                    if m is not None:
                        arr[j, : len(m)] = m
                g.create_dataset("multipliers", data=arr)
            g.attrs["status"] = br.status.name
            g.attrs["message"] = br.message
            g.attrs["success"] = br.success
            sysmeta = br.settings.get("system", {})
            g.attrs["model"] = sysmeta.get("model", "")
            g.attrs["parameters"] = _json(sysmeta.get("parameters", {}))
            g.attrs["settings"] = _json(br.settings)
            g.attrs["contband_version"] = _version()


@dataclass
class BranchTable:
    """A branch read back from an archive: columns, labels and settings."""

    name: str
    columns: dict[str, np.ndarray]
    labels: list[str]
    attrs: dict[str, Any] = field(default_factory=dict)
    coefficients: np.ndarray | None = None
    multipliers: np.ndarray | None = None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def settings(self) -> dict[str, Any]:
        """Solver and system settings stored with the branch."""
        return json.loads(self.attrs.get("settings", "{}"))

    @property
    def parameters(self) -> dict[str, Any]:
        """Model parameters stored with the branch."""
        return json.loads(self.attrs.get("parameters", "{}"))

    def special(self, label: str | None = None) -> list[tuple[int, str]]:
        """Indices and labels of labelled points."""
        return [(i, lb) for i, lb in enumerate(self.labels)
                if lb and (label is None or lb == label)]


def load(path) -> dict[str, BranchTable]:
    """Read every branch of an archive written by :func:`write`.

    Raises
    ------
    ArchiveFormatError
        If the file is not a contband archive of a known format version.
    """
    with h5py.File(path, "r") as f:
        version = f.attrs.get("format_version")
        if version is None or "branches" not in f:
            raise ArchiveFormatError(f"{path} is not a contband archive (no format_version)")
        if int(version) != FORMAT_VERSION:
            raise ArchiveFormatError(
                f"{path} has format_version {version}; this contband reads {FORMAT_VERSION}")
        out = {}
        for name, g in f["branches"].items():
            cols = {k: g[k][()] for k in g if k not in ("label", "coefficients", "multipliers")}
            labels = [s.decode() if isinstance(s, bytes) else str(s) for s in g["label"][()]]
            coeffs = g["coefficients"][()] if "coefficients" in g else None
            out[name] = BranchTable(name, cols, labels, dict(g.attrs), coeffs,
                                    g["multipliers"][()] if "multipliers" in g else None)
        return out


def write_modes(path, columns: dict[str, np.ndarray], *, model: str, frequency_scale: float,
                parameters: dict[str, Any]) -> None:
    """Write a table of linear modes (``contband modes --out``) as ``/modes/<column>``."""
    with h5py.File(path, "w") as fh:
        g = fh.create_group("modes")
        for k, v in columns.items():
            g[k] = v
        g.attrs["model"] = model
        g.attrs["frequency_scale"] = frequency_scale
        g.attrs["parameters"] = _json(parameters)
