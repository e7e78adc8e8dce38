"""Run the reproduction: the sections in turn, an archive and a report kept after each.

The archive keeps every finished section's branches, and ``report.md`` is rewritten
after each section, so a killed run keeps a report of what it finished.

Output folder::

    DIR/report.md         every quoted number beside ours, then each section's evidence
    DIR/reproduce.h5      every branch computed (surfaces as surface groups)
    DIR/values.json       the reproduced numbers with their settings (machine-readable)
    DIR/fig*.png ...      the figures
"""

from __future__ import annotations

import datetime
import importlib
import json
import logging
import os
import platform
import re
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contband._core import interrupts, scope, threads
from contband._core.errors import ContbandError, ParameterError, PathError
from contband.execution import cores
from contband.paper.context import MODES, Context
from contband.paper.report import render
from contband.paper.results import Section

#: Sections in the order of the paper (module names of :mod:`contband.paper`).
SECTIONS = ("linear", "formulations", "surfaces", "supercritical", "loading", "harmonics",
            "convergence", "domain")
#: Wall time [s] with 2 workers on 2 cores and no other job (load average 1-2, the run's
#: own), measured 2026-12-24: quick 55 s, default 214 s (a fresh clone); with other jobs
#: on the cores it grows with the load (default 1245 s at load 5-10, 2438 s at 12). The
#: CLI's help quotes them.
EXPECTED = {"quick": 55, "default": 214, "load": "1-2"}
ARCHIVE, REPORT, VALUES = "reproduce.h5", "report.md", "values.json"


@dataclass
class Reproduction:
    """What :func:`reproduce` did: ``report`` (path), ``failures``, ``sections``."""

    report: Path
    failures: dict[str, str]
    sections: list[Section]

    def section(self, name: str) -> Section:
        """The finished section ``name``."""
        for sec in self.sections:
            if sec.name == name:
                return sec
        raise KeyError(f"section {name} did not finish: {self.failures.get(name, 'not run')}")


def check_sections(names: Sequence[str] | None) -> tuple[str, ...]:
    """The sections to run, in paper order; unknown names are refused."""
    if names is None:
        return SECTIONS
    names = [n.strip() for n in names if n.strip()]
    bad = [n for n in names if n not in SECTIONS]
    if bad or not names:
        raise ParameterError(f"sections must be among {', '.join(SECTIONS)}; got "
                             f"{', '.join(bad) or 'none'}")
    return tuple(s for s in SECTIONS if s in names)


def check_out(out) -> Path:
    """The output folder: created if missing; a file or an unwritable folder is refused."""
    p = Path(os.fspath(out))
    if p.exists() and not p.is_dir():
        raise PathError(f"--out {out}: is a file; give a folder for the report, figures "
                        f"and archive")
    parent = p if p.exists() else p.parent if str(p.parent) else Path(".")
    while not parent.exists():  # mkdir -p: the first existing ancestor must be writable
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise PathError(f"--out {out}: {parent} is not writable")
    return p


@threads.managed
def reproduce(mode: str = "default", out="reproduce", *, sections: Sequence[str] | None = None,
              execution: dict | None = None, force: bool = False,
              log: Callable[[str], None] | None = None,
              command: Sequence[str] | None = None,
              keep_states: bool = False) -> Reproduction:
    """Reproduce [KL09] into the folder ``out``.

    Parameters
    ----------
    mode
        "quick" (about a minute), "default" (within 10 minutes on 2 cores) or "full"
        (converged resolution, 11 minutes on 2 cores at load 1.3-2.4).
    out
        Output folder (created).
    sections
        Names of :data:`SECTIONS` to run (default all).
    execution
        Keyword arguments of :func:`contband.execution.run_tasks` for the independent
        cases of every section (``workers``, ``executor``, ``retries``; default: one
        after the other in this process; the command line uses every core).
    force
        Overwrite ``out/reproduce.h5`` even if it is not a contband archive.
    log
        Progress lines (default: stderr).
    keep_states
        Archive the continuation states (``u``, tangent) of the sections' finished
        branches too. By default only what a finished branch needs is kept: its columns,
        labels, settings and Fourier coefficients (the states of the fully coupled model
        alone are about 0.4 MB per point). The backbones of the surfaces keep theirs
        (small; :func:`contband.paper.surfaces.from_archive` rebuilds the section's
        results from them).

    Returns
    -------
    Reproduction
        The report's path, the failed sections (name -> one line why) and the finished
        :class:`~contband.paper.results.Section` objects. A section that raises is
        reported as failed (in ``failures`` and in the report) and the others still run.
    """
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    names = check_sections(sections)
    folder = check_out(out)
    from contband.io.archive import ArchiveWriter, check_output

    if folder.exists():
        check_output(folder / ARCHIVE, force)  # before anything is computed
    folder.mkdir(parents=True, exist_ok=True)
    modules = [importlib.import_module(f"contband.paper.{n}") for n in names]
    started = datetime.datetime.now(datetime.timezone.utc)
    ctx = Context(mode=mode, out=folder, execution=dict(execution or {}), log_to=log)
    header = {"mode": f"{mode} ({', '.join(names)})",
              "started": started.strftime("%Y-%m-%d %H:%M UTC"),
              "machine": f"{platform.machine()}, {cores()} cores, Python "
                         f"{platform.python_version()}",
              "command": " ".join(command if command is not None else sys.argv)}
    done: list[Section] = []
    failures: dict[str, str] = {}
    with ArchiveWriter(folder / ARCHIVE, force=force, command=command) as writer:
        ctx.writer = writer
        for name, module in zip(names, modules):
            ctx.log(f"section {name} ({mode})")
            load0 = _load()
            try:
                # a fresh run (contband._core.scope): a section computes the same bits
                # whether or not the sections before it ran in this process
                with _collected() as messages, scope.run(fresh=True):
                    sec = module.run(ctx)
            except ContbandError as exc:
                failures[name] = f"{type(exc).__name__}: {exc}"
                ctx.log(f"section {name} failed: {failures[name]}")
            except Exception as exc:  # a bug: the other sections still run, the report says it
                where = traceback.extract_tb(exc.__traceback__)[-1]
                failures[name] = (f"internal error {type(exc).__name__}: {exc} (at "
                                  f"{Path(where.filename).name}:{where.lineno}; please report)")
                ctx.log(f"section {name} failed: {failures[name]}")
            else:
                for br in sec.branches:
                    br.name = f"{sec.name}:{br.name}"
                    writer.add_branch(br if keep_states or sec.name == "surfaces"
                                      else without_states(br))
                sec.warnings = grouped(messages)
                done.append(sec)
                said = (f"; {len(messages)} library warnings, listed in the report"
                        if messages else "")
                ctx.log(f"section {name} done in {sec.seconds:.1f} s (load {load0:.1f} -> "
                        f"{_load():.1f}){said}")
            _write(folder, done, header, failures, started)
            if interrupts.received() is not None:  # Ctrl-C or SIGTERM: no further section
                raise KeyboardInterrupt
        writer.close()
    return Reproduction(folder / REPORT, failures, done)


def without_states(branch):
    """A copy of a finished branch without continuation states (``u`` and tangent).

    What a finished branch needs stays: the per-point results, labels, settings and the
    Fourier coefficients. A branch whose ``settings["archived_dofs"] = n`` keeps the
    coefficients of its first ``n`` DOFs only (the fully coupled band: the string's, not
    the 2872 pressures; 36 MB a branch otherwise). It cannot be resumed or rebuilt as a
    :class:`Branch` (nothing is left to resume), which a finished branch does not need.
    """
    import dataclasses

    from contband.continuation.branch import Branch

    n = branch.settings.get("archived_dofs")
    pts = []
    for p in branch.points:
        data = p.data
        if n is not None and "_x" in data:
            data = dict(data, _x=np.asarray(data["_x"])[:, :n])
        pts.append(dataclasses.replace(p, u=None, tangent=None, data=data))
    return Branch(pts, branch.status, branch.name, dict(branch.settings))


@contextmanager
def _collected():
    """The ``contband`` warnings and Python warnings of a section, kept for its report.

    A section runs hundreds of continuations; their warnings (a special point located
    less precisely, a re-convergence that failed) are flags on the points concerned,
    archived with them, and would bury the progress lines on the terminal.
    """
    logger = logging.getLogger("contband")
    messages: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    saved = logger.handlers[:], logger.propagate
    logger.handlers[:] = [Collect(logging.WARNING)]
    logger.propagate = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield messages
    finally:
        logger.handlers[:], logger.propagate = saved
        messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)


def grouped(messages: Sequence[str]) -> list[tuple[int, str]]:
    """``(count, first text)`` of messages that differ only in their numbers, most first."""
    groups: dict[str, list] = {}
    for m in messages:
        key = re.sub(r"[-+]?\d[\d.eE+-]*", "#", m)
        groups.setdefault(key, [0, m])[0] += 1
    return sorted(((n, m) for n, m in groups.values()), key=lambda x: -x[0])


def _write(folder: Path, done, header, failures, started) -> None:
    """``report.md`` and ``values.json`` of the sections done so far (atomic renames)."""
    elapsed = datetime.datetime.now(datetime.timezone.utc) - started
    head = dict(header, **{"wall time": f"{elapsed.total_seconds():.0f} s",
                           "load average": f"{_load():.2f}"})
    _replace(folder / REPORT, render(done, header=head, failures=failures))
    values = {sec.name: {k: {"value": v.value, "text": v.shown(), "settings": v.settings,
                             "note": v.note} for k, v in sec.values.items()}
              for sec in done}
    _replace(folder / VALUES, json.dumps({"header": head, "failures": failures,
                                          "values": values}, indent=1, default=float))


def _replace(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")
