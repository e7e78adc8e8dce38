"""Archives of results: write and read branches (the public face of :mod:`contband.io`).

:func:`write` stores finished branches, :func:`write_modes` a table of linear modes;
:func:`read` and :func:`load` read them back (:mod:`contband.io.tables`). The pieces
live by concept, one floor each (``docs/architecture.md``):

* :mod:`~contband.io.records` -- the in-memory model; :mod:`~contband.io.journal` -- the
  append-only journal; :mod:`~contband.io.hdf5` -- the HDF5 layout and its versions;
  :mod:`~contband.io.files` -- paths, locks, atomic replacement;
* :mod:`~contband.io.calls` -- stored calls; :mod:`~contband.io.replay` -- snapshot plus
  journal; :mod:`~contband.io.provenance` -- what wrote the file;
* :mod:`~contband.io.tables` -- reading; :mod:`~contband.io.writer` -- crash-safe
  streaming during a run (:class:`ArchiveWriter`);
* :mod:`~contband.io.resume` -- continuing an interrupted run;
  :mod:`~contband.io.tasks` -- running a surface's tasks into an archive.

The names that lived here before the split (:class:`ArchiveWriter`, :func:`read`,
:func:`check_output`, :func:`journal_path`, ...) are still importable from here.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from contband._core.errors import ParameterError
from contband.continuation.branch import Branch
from contband.io import hdf5
from contband.io.calls import (  # noqa: F401 - re-exported (their old home)
    NOT_STORED,
    decode_call,
    decode_value,
    encode_call,
    encode_value,
    try_encode_call,
)
from contband.io.files import EXTENSIONS as EXTENSIONS  # noqa: F401 - re-exported
from contband.io.files import Lock, as_path, drop_journal
from contband.io.files import check_output as check_output
from contband.io.files import journal_path as journal_path
from contband.io.files import lock_path as lock_path  # noqa: F401 - re-exported
from contband.io.files import replace_atomically as replace_atomically
from contband.io.provenance import now, provenance, version
from contband.io.records import ArchiveState, branch_record, check_name
from contband.io.replay import apply as apply  # noqa: F401 - re-exported
from contband.io.replay import state_of
from contband.io.tables import (  # noqa: F401 - re-exported (their old home)
    Archive,
    BranchTable,
    SurfaceTable,
    load,
    read,
    table,
)
from contband.io.writer import ArchiveWriter as ArchiveWriter
from contband.io.writer import failed_branch as failed_branch  # noqa: F401 - re-exported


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
        rec.attrs.update(call=None, first_index=0, contband_version=version())
        if coefficients is not None:
            for p, c in zip(rec.points, coefficients[i]):
                p["coefficients"] = None if c is None else np.asarray(c)
        records.append(rec)
    p = check_output(path, force)
    lock = Lock(p)
    try:
        if mode == "a" and p.exists():
            state, _ = state_of(p)
        else:
            state = ArchiveState(provenance(command))
        for rec in records:
            state.branches[rec.name] = rec
        state.attrs.update(updated=now(), journal_id="", journal_offset=0)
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



#: Names that moved to the modules above them; still importable from here, with a warning.
_MOVED = {"surface_runner": "contband.io.tasks", "ResumeState": "contband.io.resume"}


def __getattr__(name: str):
    home = _MOVED.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    warnings.warn(f"contband.io.archive.{name} moved to {home}.{name}", DeprecationWarning,
                  stacklevel=2)
    return getattr(importlib.import_module(home), name)
