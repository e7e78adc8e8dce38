"""Amplitude--frequency--velocity surfaces: backbones over a velocity grid ([KL09] §4.3).

The paper's results are the surface :math:`A/L \\leftrightarrow F \\leftrightarrow V` of the
fundamental free vibration, shown as three families of curves:

* Fig. 6, :math:`A/L` against :math:`F` at fixed :math:`V`: the backbones themselves;
* Fig. 7, :math:`A/L` against :math:`V` at fixed :math:`F`: level sets of :math:`F`,
  :meth:`Surface.frequency_level`;
* Fig. 8, :math:`F` against :math:`V` at fixed :math:`A/L`: level sets of the amplitude,
  :meth:`Surface.amplitude_level`.

Level sets are exact where the backbones were asked for them (``frequencies=`` and
``amplitudes=`` of :func:`surface`: points located on the branch by events, labelled
``UZ``; the end ``EP`` at the top amplitude and the linear limit at :math:`A = 0` count
as well) and interpolated otherwise (cubic through four neighbouring points, flagged
``exact = False``). Figs. 7 and 8 can also be computed directly, by continuation in
:math:`V` at fixed frequency or amplitude (:func:`~contband.analyses.sweep.parameter_continuation`);
:func:`compare_level` compares the two.

A velocity at which the model has no free vibration of the mode (the backbone refuses
with :class:`~contband._core.errors.ContbandError`, e.g. ``NoSolutionError``) is kept in
the surface as an empty branch with ``Status.NO_SOLUTION`` and the reason in
``settings["refusal"]``; the other velocities are unaffected.

Archive layout (until the archive gets a surface group): the backbones are branches named
``V=0.500`` (``<name>:V=0.500`` for a named surface), next to an index branch without
points, ``surface`` (``<name>:surface``), whose ``settings["surface"]`` lists the velocities,
branch names, levels and refusals. Write ``contband.write(path, s.archive_branches())``;
read ``Surface.from_tables(contband.load(path))``.
"""

from __future__ import annotations

import inspect
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.checks import integer, number, numbers_list, pair, text
from contband._core.errors import ContbandError, ParameterError
from contband._core.status import Status
from contband._core.threads import available_cores
from contband.analyses._common import (
    CHECKS,
    check_arguments,
    refuse_unused_continuer_options,
    refuse_unused_harmonic_options,
)
from contband.analyses.backbone import backbone
from contband.continuation.branch import Branch
from contband.systems._base import System

log = logging.getLogger("contband")

#: Relative tolerance for a located point to lie on a level (events locate to ~1e-14).
LEVEL_TOL = 1e-9


# -- execution ------------------------------------------------------------------------------
def run_tasks(tasks, workers: int = 1) -> list[Branch]:
    """Run ``(function, kwargs, name)`` tasks and return their branches in task order.

    Sequential placeholder with the shape of the archive/execution layer's
    ``run_tasks`` (issue 9), which replaces it; ``workers`` is accepted for that API.
    A task interrupted by Ctrl-C (``Status.STOPPED_BY_USER``) stops the remaining ones:
    the list is then shorter than ``tasks``.
    """
    out = []
    for fn, kwargs, name in tasks:
        log.info("task %s", name)
        br = fn(**kwargs)
        out.append(br)
        if br.status is Status.STOPPED_BY_USER:
            break
    return out


#: Keyword arguments of :func:`surface` passed on to every backbone.
_BACKBONE_ARGUMENTS = frozenset(inspect.signature(backbone).parameters) - {
    "system", "amplitude", "name", "report_at", "report_at_frequency", "sink"}


def backbone_task(system: System, velocity: float, amplitude, name: str, **kwargs) -> Branch:
    """One backbone of a surface at ``velocity`` (a module-level function: picklable).

    A :class:`~contband._core.errors.ContbandError` raised by the backbone (no free
    vibration of the mode at this speed, a mode with a node at the reference DOF, ...)
    becomes an empty branch with ``Status.NO_SOLUTION`` and ``settings["refusal"]``.
    """
    try:
        br = backbone(system.with_params(velocity=velocity), amplitude, name=name, **kwargs)
    except ContbandError as exc:
        br = Branch(name=name, status=Status.NO_SOLUTION)
        br.settings.update(system=system.with_params(velocity=velocity).metadata(),
                           refusal=f"{type(exc).__name__}: {exc}")
        log.info("V = %g: no backbone (%s)", velocity, exc)  # the branch says why
    br.settings["velocity"] = float(velocity)
    return br


def _names(velocities, prefix: str) -> list[str]:
    for fmt in ("{:.3f}", "{:.6f}", "{!r}"):
        names = [("" if not prefix else prefix + ":") + "V=" + fmt.format(float(v))
                 for v in velocities]
        if len(set(names)) == len(names):
            return names
    raise ParameterError("velocities must be distinct")


def surface_tasks(system: System, velocities, amplitude: tuple[float, float], *,
                  frequencies=(), amplitudes=(), name: str = "", **backbone_kwargs):
    """The backbone tasks of a surface: ``[(backbone_task, kwargs, branch_name), ...]``.

    Inputs are validated here, before anything is computed: a wrong backbone argument
    would otherwise fail in every task.
    """
    check_arguments(system=system)
    if "velocity" not in system.p:
        raise ParameterError(f"a surface needs a model with a transport velocity "
                             f"(VacuumString, BandInAir); model '{system.name}' has none")
    unknown = sorted(set(backbone_kwargs) - _BACKBONE_ARGUMENTS)
    if unknown:
        raise ParameterError(f"unknown backbone argument(s) {', '.join(unknown)}; valid: "
                             f"{', '.join(sorted(_BACKBONE_ARGUMENTS))}")
    check_arguments(**{k: v for k, v in backbone_kwargs.items() if k in CHECKS})
    refuse_unused_harmonic_options(backbone_kwargs.get("harmonics", "auto"),
                                   backbone_kwargs.get("h_range"), backbone_kwargs.get("h_max"))
    refuse_unused_continuer_options(*(backbone_kwargs.get(k) for k in (
        "continuer", "step", "newton", "max_points")))
    if backbone_kwargs.get("start", "linear") != "linear":
        raise ParameterError("a surface starts every backbone from its linear mode "
                             "(start='linear')")
    if not (isinstance(name, str) and name == ""):  # "" is no prefix
        text("name", name)
    vel = np.asarray([system.parameter("velocity").validate(v)
                      for v in numbers_list("velocities", velocities)], float)
    if vel.size < 1:
        raise ParameterError("velocities must hold at least one value")
    if np.any(np.diff(vel) <= 0):
        raise ParameterError("velocities must increase strictly")
    a0, a1 = (number(f"amplitude[{i}]", v) for i, v in enumerate(pair("amplitude", amplitude)))
    if not (a0 >= 0 and a1 > a0):
        raise ParameterError(f"amplitude must satisfy 0 <= A0 < A1, got {a0}:{a1}")
    amps = sorted(numbers_list("amplitudes", amplitudes))
    if any(not 0 < a <= a1 for a in amps):
        raise ParameterError(f"amplitudes must lie in (0, {a1}], got {amps}")
    freqs = sorted(numbers_list("frequencies", frequencies))
    if any(not f > 0 for f in freqs):
        raise ParameterError(f"frequencies must be > 0, got {freqs}")
    names = _names(vel, name)
    # the top of the range is the terminal EP of every backbone: no UZ event there
    report = [a for a in amps if a < a1]
    return [(backbone_task, dict(system=system, velocity=float(v), amplitude=(a0, a1),
                                 name=n, report_at=report, report_at_frequency=freqs,
                                 **backbone_kwargs), n)
            for v, n in zip(vel, names)]


def surface(system: System, velocities, amplitude: tuple[float, float] = (0.0, 0.01), *,
            frequencies=(), amplitudes=(), name: str = "", workers: int = 1,
            runner=None, **backbone_kwargs) -> Surface:
    """Backbones of ``system`` at every velocity of ``velocities``, as one :class:`Surface`.

    Parameters
    ----------
    system
        A string model (``VacuumString``, ``BandInAir``); its ``velocity`` is replaced.
    velocities
        Strictly increasing non-dimensional speeds :math:`V`.
    amplitude
        ``(A0, A1)`` of every backbone (non-dimensional, :math:`A/L`).
    frequencies
        Non-dimensional frequencies :math:`F` whose level sets (Fig. 7) should be exact:
        located on every backbone.
    amplitudes
        Amplitudes :math:`A/L` whose level sets (Fig. 8) should be exact (``A1`` always is).
    name
        Prefix of the branch names (several surfaces in one archive).
    workers, runner
        ``runner(tasks, workers)`` executes the tasks (default :func:`run_tasks`, one
        after the other); ``workers`` (from 1 to 4 per core, as
        :func:`~contband.execution.max_workers`) is passed to a ``runner`` you give
        (e.g. :func:`contband.io.tasks.surface_runner`), and refused above 1 without one
        (it would have no effect).
    **backbone_kwargs
        Passed to :func:`~contband.analyses.backbone.backbone` (``harmonics``, ``eps2``,
        ``h_range``, ``mode``, ``max_points``, ``step``, ``newton``, ``progress``, ...).
    """
    if runner is not None and not callable(runner):
        raise ParameterError(f"runner must be a function runner(tasks, workers), got "
                             f"{type(runner).__name__}")
    workers = integer("workers", workers, 1, 4 * available_cores())
    if runner is None and workers > 1:
        raise ParameterError(f"workers = {workers} needs a parallel runner (the default runs "
                             "the backbones one after the other): pass runner=, e.g. "
                             "contband.io.tasks.surface_runner(None), or leave workers at 1")
    tasks = surface_tasks(system, velocities, amplitude, frequencies=frequencies,
                          amplitudes=amplitudes, name=name, **backbone_kwargs)
    vel = np.array([t[1]["velocity"] for t in tasks])
    settings = {"model": system.metadata(), "amplitude_range": [float(a) for a in amplitude],
                "frequencies": sorted(float(f) for f in frequencies),
                "amplitudes": sorted({float(a) for a in amplitudes} | {float(amplitude[1])}),
                "name": name, "names": [t[2] for t in tasks],
                "harmonics": str(backbone_kwargs.get("harmonics", "auto")),
                "mode": int(backbone_kwargs.get("mode", 1))}
    declare = getattr(runner, "declare", None)
    if declare is not None:  # e.g. an archive that writes the index once all have ended
        declare(Surface(vel, [Branch(name=t[2], status=Status.RUNNING) for t in tasks],
                        settings))
    branches = (runner or run_tasks)(tasks, workers)
    if len(branches) < len(tasks):  # interrupted: the rest is missing, say so
        for _fn, kw, n in tasks[len(branches):]:
            br = Branch(name=n, status=Status.STOPPED_BY_USER)
            br.settings.update(velocity=kw["velocity"], refusal="not computed (interrupted)")
            branches.append(br)
    return Surface(vel, list(branches), settings)


# -- results --------------------------------------------------------------------------------
def _cols(br, keys):
    """Columns ``keys`` and the labels of a Branch or an archived BranchTable."""
    if isinstance(br, Branch):
        return {k: br.column(k) for k in keys}, [p.label for p in br.points]
    return ({k: np.asarray(br.columns[k], float) if k in br.columns else
             np.full(len(br), np.nan) for k in keys}, list(br.labels))


def _status(br) -> str:
    if isinstance(br, Branch):
        return br.status.name
    return str(br.attrs.get("status", ""))


@dataclass
class Level:
    """Crossings of one level by every backbone of a surface, one entry per crossing.

    Attributes
    ----------
    key, value
        The level: ``"F"`` or ``"amplitude"`` and its value.
    other
        The other coordinate's name (``"amplitude"`` or ``"F"``).
    velocity, result
        Speed and the other coordinate of each crossing.
    order
        Rank of the crossing along its backbone from the linear limit (0: the first).
    exact
        True for located points (to about 1e-12), False for interpolated crossings.
    index
        Point index in the backbone (located points), or -1.
    harmonics
        Harmonic count of the located point (NaN for interpolated crossings).
    """

    key: str
    value: float
    other: str
    velocity: np.ndarray
    result: np.ndarray
    order: np.ndarray
    exact: np.ndarray
    index: np.ndarray
    harmonics: np.ndarray | None = None

    def primary(self) -> tuple[np.ndarray, np.ndarray]:
        """``(V, result)`` of the first crossing of every backbone, sorted by V."""
        m = self.order == 0
        i = np.argsort(self.velocity[m], kind="stable")
        return self.velocity[m][i], self.result[m][i]

    def at(self, velocity: float, near: float | None = None) -> float:
        """The crossing at ``velocity`` (the one nearest ``near``, else the first); NaN if none."""
        m = np.abs(self.velocity - velocity) <= 1e-12 * max(1.0, abs(velocity))
        if not m.any():
            return math.nan
        res, order = self.result[m], self.order[m]
        if near is None:
            return float(res[np.argmin(order)])
        return float(res[np.argmin(np.abs(res - near))])


@dataclass
class Surface:
    """Backbones over a velocity grid ([KL09] Figs. 6--8).

    Attributes
    ----------
    velocities
        The speeds, increasing.
    branches
        One backbone per speed (a :class:`Branch`, or a ``BranchTable`` read from an
        archive); an empty one (``Status.NO_SOLUTION``) where the model refused.
    settings
        Model metadata, amplitude range, exact levels, branch names.
    """

    velocities: np.ndarray
    branches: list
    settings: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.branches)

    def branch(self, velocity: float):
        """The backbone at ``velocity`` (exact match of a grid value)."""
        i = np.flatnonzero(np.abs(self.velocities - velocity) <= 1e-12 * max(1, abs(velocity)))
        if not i.size:
            raise ParameterError(f"velocity {velocity} is not on the surface's grid "
                                 f"({', '.join(f'{v:g}' for v in self.velocities)})")
        return self.branches[int(i[0])]

    @property
    def refusals(self) -> dict[float, str]:
        """Velocities without a backbone and why (the model's one-line reason)."""
        out = {}
        for v, br in zip(self.velocities, self.branches):
            if len(br) == 0:
                out[float(v)] = br.settings.get("refusal", _status(br))
        return out

    def _level(self, key: str, other: str, value: float) -> Level:
        vs, res, order, exact, index, harm = [], [], [], [], [], []
        for v, br in zip(self.velocities, self.branches):
            n = self.window_length(br)
            if n < 2:
                continue
            cols, labels = _cols(br, [key, other, "harmonics"])
            found = _crossings(cols[key][:n], cols[other][:n], labels[:n], value)
            for o, (_pos, r, ex, ix) in enumerate(found):
                vs.append(v)
                res.append(r)
                order.append(o)
                exact.append(ex)
                index.append(ix)
                harm.append(cols["harmonics"][ix] if ix >= 0 else np.nan)
        return Level(key, float(value), other, np.array(vs, float), np.array(res, float),
                     np.array(order, int), np.array(exact, bool), np.array(index, int),
                     np.array(harm, float))

    def window_length(self, branch) -> int:
        """Points of ``branch`` before it first leaves the amplitude window ``(A0, A1)``.

        A backbone ends at ``A1``; one that passes ``A1`` without ending there (its end
        point could not be located, e.g. where the frequency passes through zero) is cut
        where it first exceeds ``A1``: level sets and plots use this part only.
        """
        if len(branch) == 0:
            return 0
        a1 = self.settings.get("amplitude_range", [0.0, math.inf])[1]
        amp = _cols(branch, ["amplitude"])[0]["amplitude"]
        out = np.flatnonzero(amp > a1 * (1.0 + 1e-9))
        return int(out[0]) if out.size else len(branch)

    def frequency_level(self, frequency: float) -> Level:
        """Crossings of :math:`F` = ``frequency``: :math:`A/L` against :math:`V` (Fig. 7)."""
        return self._level("F", "amplitude", frequency)

    def amplitude_level(self, amplitude: float) -> Level:
        """Crossings of :math:`A/L` = ``amplitude``: :math:`F` against :math:`V` (Fig. 8)."""
        return self._level("amplitude", "F", amplitude)

    def sheet(self, amplitudes) -> np.ndarray:
        """:math:`F` on the grid ``velocities x amplitudes``: the first crossing of each level.

        The primary sheet of the surface (from the linear limit up to each amplitude),
        NaN where a backbone does not reach the amplitude. Shape ``(n_V, n_A)``; between
        located points the values are interpolated (:meth:`amplitude_level`).
        """
        out = np.full((len(self.velocities), len(amplitudes)), np.nan)
        for j, a in enumerate(amplitudes):
            v, f = self.amplitude_level(a).primary()
            idx = np.searchsorted(self.velocities, v)
            out[idx, j] = f
        return out

    def point_index(self, velocity: float, amplitude: float) -> int | None:
        """Index of the first located point at ``amplitude`` on the backbone at ``velocity``.

        ``amplitude = 0`` gives the linear limit; ``None`` when the backbone has no such
        located point (not asked for with ``amplitudes=``, or it refused).
        """
        lev = self.amplitude_level(amplitude)
        m = ((np.abs(lev.velocity - velocity) <= 1e-12 * max(1, abs(velocity)))
             & lev.exact)
        if not m.any():
            return None
        return int(lev.index[m][np.argmin(lev.order[m])])

    # -- archive --------------------------------------------------------------------------
    @property
    def index_name(self) -> str:
        """Name of the index branch in an archive."""
        name = self.settings.get("name", "")
        return f"{name}:surface" if name else "surface"

    def archive_branches(self) -> list[Branch]:
        """The index branch followed by every backbone, for ``contband.write``."""
        return [self.index_branch()] + list(self.branches)

    def index_branch(self) -> Branch:
        """The index branch (no points): velocities, branch names, levels, refusals."""
        if not all(isinstance(b, Branch) for b in self.branches):
            raise ParameterError("a surface read from an archive is already archived")
        index = Branch(name=self.index_name, status=Status.REACHED_END)
        index.settings.update(analysis="surface", system=self.settings.get("model", {}))
        index.settings["surface"] = dict(
            self.settings, kind="surface", velocities=[float(v) for v in self.velocities],
            branches=[b.name for b in self.branches],
            status=[b.status.name for b in self.branches],
            refusals={f"{v:.12g}": r for v, r in self.refusals.items()})
        return index

    @classmethod
    def from_tables(cls, tables: dict, name: str = "") -> Surface:
        """The surface ``name`` of an archive read with ``contband.load``."""
        if not isinstance(tables, dict):
            raise ParameterError(f"from_tables needs the dict of contband.load(path), got "
                                 f"{type(tables).__name__}")
        key = f"{name}:surface" if name else "surface"
        if key not in tables:
            raise ParameterError(f"the archive holds no surface {key!r}; it has "
                                 f"{', '.join(sorted(tables))}")
        meta = tables[key].settings["surface"]
        # the backbones are branches of their own or (contband surface --out) the
        # members of the archive's surface group: "surface/V=0.500"
        group = meta.get("group", "surface")
        missing = [n for n in meta["branches"] if n not in tables
                   and f"{group}/{n}" not in tables]
        if missing:
            raise ParameterError(f"the surface {key!r} lacks {len(missing)} of its "
                                 f"{len(meta['branches'])} backbones ({', '.join(missing[:3])}"
                                 f"{', ...' if len(missing) > 3 else ''}); if its run was "
                                 "interrupted, 'contband resume' computes them")
        branches = [tables[n] if n in tables else tables[f"{group}/{n}"]
                    for n in meta["branches"]]
        settings = {k: v for k, v in meta.items() if k not in ("velocities", "branches")}
        return cls(np.asarray(meta["velocities"], float), branches, settings)


def _crossings(y: np.ndarray, z: np.ndarray, labels: list[str], y0: float):
    """Crossings of ``y = y0`` along a branch: ``(position, z, exact, index)`` in path order.

    Located points (``UZ``/``EP`` labels, and the linear limit for ``y0 = 0``) that lie on
    the level are exact; other sign changes of ``y - y0`` between consecutive points are
    interpolated by a cubic through the four neighbouring points, parametrised by the
    chord length in the normalised ``(y, z)`` plane.
    """
    y = np.asarray(y, float)
    z = np.asarray(z, float)
    ok = np.isfinite(y) & np.isfinite(z)
    d = y - y0
    tol = LEVEL_TOL * max(abs(y0), 1e-300)
    on = ok & (np.abs(d) <= tol) & np.array([lb in ("UZ", "EP") or (y0 == 0 and i == 0)
                                             for i, lb in enumerate(labels)], bool)
    d = np.where(on, 0.0, d)
    out = [(float(i), float(z[i]), True, int(i)) for i in np.flatnonzero(on)]
    idx = np.flatnonzero(ok[:-1] & ok[1:] & (d[:-1] * d[1:] < 0))
    if idx.size:
        span_y = np.ptp(y[ok]) or 1.0
        span_z = np.ptp(z[ok]) or 1.0
        for i in idx:
            out.append((i + 0.5, _interpolate(y, z, i, y0, span_y, span_z), False, -1))
    out.sort(key=lambda c: c[0])
    return out


def _interpolate(y, z, i, y0, span_y, span_z) -> float:
    """``z`` where the cubic through points ``i-1..i+2`` meets ``y = y0`` between ``i, i+1``."""
    from scipy.optimize import brentq  # scipy.optimize costs 0.1 s at import: when used

    lo, hi = max(0, i - 1), min(len(y), i + 3)
    yy, zz = y[lo:hi], z[lo:hi]
    t = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(yy) / span_y, np.diff(zz) / span_z))])
    deg = len(t) - 1
    py = np.polyfit(t, yy, deg)
    pz = np.polyfit(t, zz, deg)
    a, b = t[i - lo], t[i - lo + 1]
    if b <= a:  # repeated point
        return float(z[i])
    fa, fb = np.polyval(py, a) - y0, np.polyval(py, b) - y0
    if not fa * fb < 0:  # the cubic misses the level in rounding: the chord meets it
        w = (y0 - y[i]) / (y[i + 1] - y[i]) if y[i + 1] != y[i] else 0.5
        return float(z[i] + min(max(w, 0.0), 1.0) * (z[i + 1] - z[i]))
    ts = brentq(lambda s: np.polyval(py, s) - y0, a, b, xtol=1e-15 * max(b, 1.0))
    return float(np.polyval(pz, ts))


def compare_level(level: Level, direct, column: str) -> np.ndarray:
    """Direct continuation against a level set, at the surface's velocities.

    Parameters
    ----------
    level
        A level of the surface (:meth:`Surface.frequency_level` or ``amplitude_level``).
    direct
        A branch continued in the velocity at the same fixed ``F`` or ``A/L`` (a
        :class:`Branch` or ``BranchTable``), with points at the grid velocities (e.g.
        ``report_at=`` the grid, or its ends).
    column
        The compared column, ``"amplitude"`` (Fig. 7) or ``"F"`` (Fig. 8).

    Returns
    -------
    numpy.ndarray
        Rows ``(V, level value, direct value, difference, H level, H direct)`` for every
        direct point on a grid velocity that has an exact crossing (the crossing nearest
        the direct value), in the order of the direct branch. Equal harmonic counts
        measure the level-set extraction (same discretization); different ones also
        the truncation error of the smaller count.
    """
    cols, _ = _cols(direct, ["lam", column, "harmonics"])
    lam = cols["lam"]
    rows = []
    for j in range(len(lam)):
        v, val = lam[j], cols[column][j]
        sel = (np.abs(level.velocity - v) <= 1e-10 * max(1.0, abs(v))) & level.exact
        if not sel.any() or not np.isfinite(val):
            continue
        k = np.argmin(np.abs(level.result[sel] - val))
        ref = level.result[sel][k]
        h = level.harmonics[sel][k] if level.harmonics is not None else np.nan
        rows.append((float(level.velocity[sel][k]), float(ref), float(val), float(val - ref),
                     float(h), float(cols["harmonics"][j])))
    return np.array(rows, float).reshape(-1, 6)
