"""[KL09] §4.3, Figs. 6-9: the amplitude-frequency-velocity surface, in vacuum and in air.

The fundamental free vibration of the moving string (``VacuumString``) and of the band in
air (``BandInAir``, decomposed formulation, graded fluid mesh) as a surface over the
amplitude :math:`A/L`, the frequency :math:`F` and the transport speed :math:`V`:

* **Fig. 6**: one backbone :math:`A/L(F)` per speed of a grid
  (:func:`contband.analyses.surface.surface`, streamed into the archive by
  ``ctx.runner``), with the Fig. 9 points and the amplitudes of Fig. 8 located exactly;
* **Fig. 7**: :math:`A/L` against :math:`V` at fixed :math:`F`, read off the surface (its
  level sets, exact at the located frequencies) and computed directly by continuation in
  :math:`V` at fixed frequency (``parameter_continuation(..., frequency=F * omega_l0,
  free=True)``); both are compared at the grid speeds;
* **Fig. 8**: :math:`F` against :math:`V` at fixed :math:`A/L` (air thick, vacuum thin):
  level sets and direct continuation at fixed amplitude, which holds the requested
  amplitude exactly;
* **Fig. 9**: :math:`w(x, t)` over one period at the paper's points
  (:func:`contband.analyses.shapes.deflection_at`), with the spatial phase span of the
  first harmonic, mid-span and span-maximum amplitudes. At V = 1.4 in air the linear
  fundamental does not exist (the backbone refuses); the finite-amplitude branch is
  started from the rotating wave (:func:`~contband.analyses.supercritical.
  supercritical_backbone`).

:func:`run` is the section of ``contband reproduce``; :func:`compute` is the same
computation for one model without a :class:`~contband.paper.context.Context` (used by
``studies/surface_*``), :func:`from_archive` rebuilds its result from an archive and
:func:`draw` draws the figures for either.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.errors import ContbandError
from contband._core.status import Status
from contband.analyses.backbone import backbone
from contband.analyses.shapes import deflection_at
from contband.analyses.supercritical import supercritical_backbone
from contband.analyses.surface import Surface, compare_level, surface
from contband.analyses.sweep import parameter_continuation
from contband.continuation.branch import Branch
from contband.paper.results import Section, Value, markdown_table

#: Fig. 9: velocities and the two amplitudes drawn at each (1e-4 stands for "A/L ~ 0").
FIG9 = ((0.0, (1e-4, 0.01)), (0.6, (1e-4, 0.01)), (0.99, (1e-4, 0.01)), (1.4, (0.0078, 0.01)))
#: A backbone whose frequency leaves (0, F_SUSPECT] inside the amplitude window is not the
#: fundamental's (before the physical mode was followed above V = 1, issue 8, spurious
#: starts at F = 13.5 ... 44 came out here): reported as suspect, left out of figures and
#: level sets.
F_SUSPECT = 5.0
#: Rows of a level-set comparison differing by more than this (relative) at equal H are
#: another solution (another sheet of the multivalued surface), not an error.
SAME_SHEET = 1e-8
#: The amplitude window of every backbone (A/L), as in [KL09] Figs. 6-8.
AMPLITUDE_MAX = 0.01
#: The amplitude whose nonlinear critical speed (smallest F in Fig. 8) is the value of
#: ``fig8_critical_speed`` (its direct continuation reaches V = 1.5 in vacuum and in air).
FIG8_CRITICAL = 0.005

#: The full grid of the studies: 34 speeds, sub- and supercritical.
GRID_FULL = tuple(float(v) for v in np.round(np.r_[np.arange(0.0, 0.951, 0.05), 0.97, 0.99,
                                                    1.01, 1.03, np.arange(1.05, 1.501, 0.05)], 4))
GRID_DEFAULT = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 0.99, 1.01, 1.03, 1.05, 1.1, 1.2, 1.3,
                1.4, 1.5)
GRID_QUICK = (0.0, 0.6, 0.65, 0.99, 1.4)
#: The subcritical frequency levels of Fig. 7 (default and full): the family from low
#: amplitude at high speed up to the linear F(V = 0) (vacuum 1.003, air 0.279) and above
#: it, where a curve starts at V = 0 at finite amplitude; air: the paper's limit 0.221.
FIG7_VACUUM = (0.2, 0.4, 0.6, 0.8, 0.95, 1.05, 1.1)
FIG7_AIR = (0.1, 0.15, 0.2, 0.221, 0.25, 0.27, 0.29, 0.31)


# -- what is computed -----------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    """What the surface part of one model computes, at one resolution.

    Attributes
    ----------
    label
        ``"vacuum"`` (``VacuumString``) or ``"air"`` (``BandInAir``).
    velocities
        Speeds of the backbones (the Fig. 9 speeds are added).
    n_elements, mesh_level
        String elements; fluid mesh level (air only).
    control
        Harmonic control of every continuation: ``harmonics`` and ``eps2`` or ``tol``.
    check
        The other harmonic control (``eps2`` where ``control`` has ``tol`` and vice versa),
        applied to the backbones at ``check_velocities``: what H each criterion needs.
    fig7
        ``(F, (V0, V1))``: fixed-frequency levels and the window of their direct continuation.
    fig8, fig8_range
        Fixed-amplitude levels and the window of their direct continuation.
    max_points
        Points per backbone (``None``: the library's default).
    supercritical_harmonics
        H of the rotating-wave-started backbone at V = 1.4 (air), where the linear
        fundamental does not exist.
    mode
        The resolution mode it belongs to (:func:`plans`).
    """

    label: str
    velocities: tuple[float, ...]
    n_elements: int
    mesh_level: int = 1
    control: dict = field(default_factory=dict)
    check: dict = field(default_factory=dict)
    check_velocities: tuple[float, ...] = ()
    fig7: tuple = ()
    fig8: tuple[float, ...] = ()
    fig8_range: tuple[float, float] = (0.0, 1.5)
    max_points: int | None = None
    supercritical_harmonics: int = 8
    mode: str = ""

    def system(self):
        """The model: ``VacuumString`` or ``BandInAir`` (decomposed, default fluid mesh)."""
        from contband.systems.fluid.band import BandInAir
        from contband.systems.string.vacuum import VacuumString

        if self.label == "vacuum":
            return VacuumString(n_elements=self.n_elements)
        return BandInAir(n_elements=self.n_elements, mesh_level=self.mesh_level)

    def grid(self) -> np.ndarray:
        """The backbone speeds: ``velocities`` and the Fig. 9 speeds, sorted."""
        extra = [v for v, _ in FIG9]
        return np.unique(np.round(np.r_[np.asarray(self.velocities, float), extra], 10))

    def backbone_kwargs(self) -> dict:
        """Keyword arguments of every backbone."""
        kw = dict(self.control)
        if self.max_points is not None:
            kw["max_points"] = self.max_points
        return kw


def control_text(control: dict) -> str:
    """A harmonic control as text: "H = 4 (fixed)", "H adaptive 4..32, eps2 = 0.1", ..."""
    h = control.get("harmonics", "auto")
    if h != "auto":
        return f"H = {h} (fixed)"
    lo, hi = control.get("h_range", (4, 32))
    if control.get("eps2") is not None:
        return f"H adaptive {lo}..{hi} by [KL09]'s eps2 = {control['eps2']:g}"
    return f"H adaptive {lo}..{hi} by the accuracy contract tol = {control.get('tol', 1e-4):g}"


def model_text(system) -> str:
    """Mesh of a model: string elements, and fluid formulation, mesh and size in air."""
    s = f"{system.p['n_elements']} string elements"
    if hasattr(system, "n_fluid"):
        p = system.p
        mesh = p["fluid_mesh"] if p["mesh_level"] >= 1 else "coarse"
        s += (f", {p['formulation']} fluid, {mesh} fluid mesh level {p['mesh_level']} "
              f"({system.n_fluid} fluid DOFs), radiation {p['radiation']}")
    return s


def plans(mode: str) -> dict[str, Plan]:
    """The vacuum and air plans of a resolution mode (``quick``, ``default``, ``full``).

    See :func:`_plans` for what each mode computes.
    """
    return {lab: dataclasses.replace(p, mode=mode) for lab, p in _plans(mode).items()}


def _plans(mode: str) -> dict[str, Plan]:
    """The plans of each mode.

    quick: 6 elements, fluid level 0, H = 4 fixed, five speeds, one level of each figure
    (a few seconds). default: 12 elements (the paper's), fluid level 1, [KL09]'s
    eps2 = 0.1, sixteen speeds (measured: eps2 = 0.1 is several times cheaper than
    tol = 1e-4, which at V = 0.99 in air takes a minute and misses the tolerance with 32
    harmonics). full: the studies' 34 speeds, every level of the studies, tol = 1e-4.
    """
    eps2 = dict(harmonics="auto", eps2=0.1)
    tol = dict(harmonics="auto", tol=1e-4)
    if mode == "quick":
        common = dict(velocities=GRID_QUICK, n_elements=6, mesh_level=0,
                      control=dict(harmonics=4), check=eps2, check_velocities=(0.6,),
                      fig8_range=(0.6, 0.99), supercritical_harmonics=4)
        return {"vacuum": Plan("vacuum", fig7=((0.7, (0.5, 0.8)),), fig8=(0.005,), **common),
                "air": Plan("air", fig7=((0.23, (0.5, 0.8)), (0.29, (0.0, 0.5))),
                            fig8=(0.005,), **{**common, "check_velocities": ()})}
    if mode == "default":
        common = dict(velocities=GRID_DEFAULT, n_elements=12, mesh_level=1, control=eps2,
                      check=tol, max_points=150, fig8_range=(0.0, 1.5))
        sub, sup = (0.0, 0.99), (1.01, 1.5)
        return {"vacuum": Plan("vacuum", fig7=tuple((f, sub) for f in FIG7_VACUUM)
                               + ((0.2, sup), (0.5, sup)),
                               fig8=(0.005, 0.01), check_velocities=(0.0, 0.6, 0.99, 1.4),
                               **common),
                "air": Plan("air", fig7=tuple((f, sub) for f in FIG7_AIR)
                            + ((0.15, sup), (0.3, sup)),
                            fig8=(0.005, 0.0078, 0.01), check_velocities=(0.0, 0.6),
                            **common)}
    common = dict(velocities=GRID_FULL, n_elements=12, mesh_level=1, control=tol, check=eps2,
                  fig8=(0.0025, 0.005, 0.0078, 0.01), fig8_range=(0.0, 1.5))
    sub, sup = (0.0, 0.99), (1.01, 1.5)
    return {"vacuum": Plan("vacuum", fig7=tuple((f, sub) for f in FIG7_VACUUM)
                           + ((0.2, sup), (0.5, sup), (0.8, sup)),
                           check_velocities=(0.0, 0.6, 0.99, 1.4), **common),
            "air": Plan("air", fig7=tuple((f, sub) for f in FIG7_AIR + (0.12, 0.18))
                        + ((0.15, sup), (0.3, sup), (0.45, sup)),
                        check_velocities=(0.0, 0.6, 0.99), **common)}


# -- tasks ----------------------------------------------------------------------------------
def direct_task(system, kind: str, level: float, window, name: str, control: dict,
                report_at=(), amplitude_max: float = AMPLITUDE_MAX) -> Branch:
    """One continuation of the section (a module-level function: it runs in a worker).

    ``kind``: ``"fig7"`` (free vibration at fixed F = ``level`` continued in V over
    ``window``), ``"fig8"`` (at fixed A/L = ``level``), ``"supercritical"`` (the backbone at
    V = ``window[0]`` started from the rotating wave at A/L = ``level``, over
    ``(level, window[1])``) or ``"check"`` (the backbone at V = ``window[0]`` with the
    harmonic control ``control``). A :class:`~contband._core.errors.ContbandError`
    becomes an empty branch with ``settings["refusal"]``.
    """
    try:
        if kind == "fig7":
            br = parameter_continuation(system, "velocity", window,
                                        frequency=level * system.frequency_scale(), free=True,
                                        amplitude_max=amplitude_max, report_at=report_at,
                                        branch_name=name, **control)
        elif kind == "fig8":
            br = parameter_continuation(system, "velocity", window, amplitude=level,
                                        report_at=report_at, branch_name=name, **control)
        elif kind == "supercritical":
            br = _supercritical(system.with_params(velocity=window[0]),
                                (0.99 * level, window[1]), level, report_at, control)
            br.name = name
        else:
            br = backbone(system.with_params(velocity=window[0]), (0.0, amplitude_max),
                          name=name, **control)
    except ContbandError as exc:
        br = Branch(name=name, status=Status.NO_SOLUTION)
        br.settings["refusal"] = f"{type(exc).__name__}: {exc}"
    br.settings.update(paper_kind=kind, paper_level=float(level),
                       paper_window=[float(w) for w in window], paper_control=dict(control))
    return br


def _supercritical(system, amplitude, level, report_at, control) -> Branch:
    """The rotating-wave-started backbone, from A/L = ``level`` or else inside its range.

    Started at ``level`` itself the HB solution is the rotating wave's there (the branch
    meets branch points on its way, which can move it to another family at lower
    amplitude); where the rotating wave does not reach ``level`` (a coarse mesh loses the
    linear mode at the effective speed), from the middle of the branch's range.
    """
    from contband._core.errors import NoSolutionError

    try:
        br, _ = supercritical_backbone(system, amplitude, start_amplitude=level,
                                       report_at=report_at, **control)
        br.settings["paper_start"] = level
    except NoSolutionError:
        br, info = supercritical_backbone(system, amplitude, report_at=report_at, **control)
        br.settings["paper_start"] = info.get("rotating_wave", {}).get("amplitude")
    return br


def tasks(plan: Plan, system) -> list:
    """``(direct_task, kwargs, name)`` of a plan: Figs. 7, 8, the supercritical start, checks.

    The longest first (fixed-amplitude continuations through V = 1), so that parallel
    workers finish together.
    """
    grid = plan.grid()
    lab = plan.label
    out = []
    for a in sorted(plan.fig8, reverse=True):
        v0, v1 = plan.fig8_range
        at = sorted({float(v) for v in grid if v0 < v < v1} | ({1.0} if v0 < 1 < v1 else set()))
        out.append(dict(kind="fig8", level=a, window=(v0, v1), name=f"{lab}:fig8:A={a:g}",
                        report_at=at))
    for k, (f, (v0, v1)) in enumerate(plan.fig7):
        at = [float(v) for v in grid if v0 < v < v1]
        out.append(dict(kind="fig7", level=f, window=(v0, v1),
                        name=f"{lab}:fig7:{k}:F={f:g}", report_at=at))
    if lab == "air":
        # one rotating-wave start per Fig. 9 amplitude, each the HB solution there: the
        # branch from the lower one folds before it reaches the upper (at A/L 0.0087 on
        # 12 elements); where the rotating wave does not exist at an amplitude (a coarse
        # mesh), the branch starts inside its range and is followed to the amplitude
        v, amps = FIG9[-1]
        for a in sorted(amps):
            out.append(dict(kind="supercritical", level=a, window=(v, 1.01 * max(amps)),
                            name=f"{lab}:supercritical:V={v:.3f}:A={a:g}", report_at=list(amps),
                            control=dict(harmonics=plan.supercritical_harmonics)))
    for v in plan.check_velocities:
        out.append(dict(kind="check", level=0.0, window=(v, v), name=f"{lab}:check:V={v:.3f}",
                        control=dict(plan.check)))
    for kw in out:
        kw.setdefault("control", dict(plan.control))
        kw["system"] = system
    return [(direct_task, kw, kw["name"]) for kw in out]


def run_directs(task_list, execution: dict | None = None) -> list[Branch]:
    """Run :func:`tasks` through :func:`contband.execution.run_tasks`; branches in order."""
    from contband.execution import Task, run_tasks

    jobs = [Task(fn, kw, name) for fn, kw, name in task_list]
    out = []
    for job, r in zip(jobs, run_tasks(jobs, **(execution or {}))):
        if not isinstance(r, Branch):  # a Failure (the task raised something unforeseen)
            error = getattr(r, "error", repr(r))
            r = Branch(name=job.name, status=Status.START_FAILED)
            r.settings.update(refusal=f"the task failed: {error}",
                              paper_kind=job.kwargs["kind"],
                              paper_level=float(job.kwargs["level"]),
                              paper_window=list(job.kwargs["window"]))
        out.append(r)
    return out


# -- results --------------------------------------------------------------------------------
def _first_line(why: str) -> str:
    """The reason of a refusal in one line: its first clause, without the error class."""
    why = why.split(": ", 1)[1] if why.split(": ", 1)[0].endswith("Error") else why
    return why.split("; ")[0]


@dataclass
class ModelResult:
    """The surface part of one model: backbones, direct continuations and comparisons.

    Attributes
    ----------
    plan, system
        What was computed, on which model.
    surface
        Every backbone (empty ones where the model refused).
    good
        The backbones used in figures and level sets (no empty, no suspect one).
    suspect
        ``{V: why}`` of the backbones left out by the :data:`F_SUSPECT` guard.
    directs
        Branches of :func:`tasks` (Figs. 7, 8, the supercritical start, the checks).
    fig7, fig8
        Comparison rows ``(level, V, level-set value, direct value, diff, H surface,
        H direct)`` of every direct branch against the surface.
    fig9
        Rows of :func:`fig9_rows`.
    seconds
        ``{"surface": ..., "directs": ...}`` wall times.
    """

    plan: Plan
    system: Any
    surface: Surface
    good: Surface
    suspect: dict
    directs: list
    fig7: np.ndarray
    fig8: np.ndarray
    fig9: list
    seconds: dict

    def kind(self, kind: str) -> list[Branch]:
        """Direct branches of one kind (``fig7``, ``fig8``, ``supercritical``, ``check``)."""
        return [b for b in self.directs if b.settings.get("paper_kind") == kind]


def suspects(surf: Surface) -> dict[float, str]:
    """``{V: why}`` of the backbones that are not the fundamental's, or not resolved.

    Left out of figures and level sets: a backbone whose F leaves ``(0, F_SUSPECT]`` in
    the amplitude window; one that used up its points without ending (``MAX_POINTS``: it
    wanders through branch points); one with a quarter or more of its points above the
    harmonic tolerance even at the largest count (not converged in H).
    """
    out = {}
    for v, br in zip(surf.velocities, surf.branches):
        n = surf.window_length(br)
        if n == 0:
            continue
        f, a = br.column("F")[:n], br.column("amplitude")[:n]
        bad = np.flatnonzero(~(f <= F_SUSPECT))
        n_bp = sum(1 for p in br.points[:n] if p.label == "BP")
        missed = sum(1 for p in br.points[:n] if p.data.get("tolerance_met", True) is False)
        if bad.size:
            i = int(bad[0])
            n_bp = sum(1 for p in br.points[:i] if p.label == "BP")
            out[float(v)] = (f"F = {f[i]:.4g} > {F_SUSPECT:g} at A/L = {a[i]:.2g} (point {i} "
                             f"of {len(br)}, after {n_bp} branch points; F(A=0) = {f[0]:.4g})")
        elif br.status == Status.MAX_POINTS:
            out[float(v)] = (f"it used its {len(br)} points without ending (through {n_bp} "
                             f"branch points; F from {f[0]:.4g} to {f.min():.4g} … "
                             f"{f.max():.4g}): it wanders, not the fundamental's backbone")
        elif missed >= 0.25 * n:
            out[float(v)] = (f"{missed} of its {n} points miss the harmonic tolerance even "
                             "at the largest count: not converged in H")
    return out


def plausible(surf: Surface, suspect: dict) -> Surface:
    """The surface without empty backbones and without the suspect ones."""
    keep = [i for i, (v, b) in enumerate(zip(surf.velocities, surf.branches))
            if len(b) and float(v) not in suspect]
    return Surface(surf.velocities[keep], [surf.branches[i] for i in keep], surf.settings)


def _located(br: Branch, amplitude: float) -> int | None:
    """Index of the first located point (UZ/EP) of ``br`` at ``amplitude``."""
    for i, p in enumerate(br.points):
        if p.label in ("UZ", "EP") and abs(p.data["amplitude"] / amplitude - 1) <= 1e-9:
            return i
    return None


def continuous_length(br: Branch) -> int:
    """Points of a continuation in V before it first jumps to another solution.

    A branch continued in V turns back only at a fold, which is located and labelled
    ``LP``; a reversal of the direction of V without one is a jump (e.g. when a raised
    harmonic count re-converges onto another solution near V = 1). The figures, the
    critical-speed search and the Fig. 9 notes use the points before it.
    """
    lam = br.column("lam") if len(br) else np.zeros(0)
    for i in range(1, lam.size - 1):
        if (lam[i] - lam[i - 1]) * (lam[i + 1] - lam[i]) < 0 and "LP" not in (
                br.points[i].label, br.points[i + 1].label, br.points[i - 1].label):
            return i + 1
    return lam.size


def _prefix(br: Branch) -> Branch:
    """``br`` up to :func:`continuous_length` (the same object if it does not jump)."""
    n = continuous_length(br)
    if n == len(br):
        return br
    return Branch(list(br.points[:n]), br.status, br.name, dict(br.settings))


def _jump_text(br: Branch) -> str:
    n = continuous_length(br)
    if n == len(br):
        return ""
    h = br.column("harmonics")
    return (f"jumps to another solution after V = {br.column('lam')[n - 1]:.4f} "
            f"(H {h[n - 1]:.0f} -> {h[n]:.0f}); drawn up to there")


def fig9_points(res_surface: Surface, directs: list) -> list[tuple]:
    """``(V, A/L, source, branch, index)`` of the Fig. 9 points.

    From the surface's located points where a (plausible) backbone has them; else from the
    rotating-wave-started backbone (air at V = 1.4); else from a fixed-amplitude (Fig. 8)
    continuation through that speed; ``source = "no branch"`` otherwise.
    """
    out = []
    for v, amps in FIG9:
        for a in amps:
            on_grid = np.any(np.abs(res_surface.velocities - v) <= 1e-12)
            i = res_surface.point_index(v, a) if on_grid else None
            if i is not None:
                out.append((v, a, "backbone", res_surface.branch(v), i))
                continue
            hit = None
            # the rotating-wave branch started at this amplitude first
            for br in sorted(directs, key=lambda b: b.settings.get("paper_level") != a):
                kind = br.settings.get("paper_kind")
                if kind == "supercritical" and len(br) and abs(br.settings["paper_window"][0]
                                                                - v) <= 1e-12:
                    j = _located(br, a)
                    if j is not None:
                        hit = (v, a, "rotating-wave backbone", br, j)
                        break
            for br in directs if hit is None else ():
                if br.settings.get("paper_kind") == "fig8" and br.settings["paper_level"] == a:
                    lam = br.column("lam")[:continuous_length(br)] if len(br) else []
                    j = np.flatnonzero(np.abs(lam - v) <= 1e-10) if len(br) else []
                    if len(j):
                        hit = (v, a, "fixed-A continuation", br, int(j[0]))
                        break
            out.append(hit or (v, a, "no branch", None, None))
    return out


def fig9_rows(res_surface: Surface, directs: list, refusals: dict) -> list[dict]:
    """The Fig. 9 table's rows: F, phase span, mid-span and span-max A/L, H, source."""
    rows = []
    for v, a, source, br, i in fig9_points(res_surface, directs):
        row = dict(V=v, A=a, source=source)
        if br is None:
            why = [_first_line(refusals[v])] if v in refusals else []
            why += ["rotating-wave start: " + _first_line(b.settings.get("refusal", ""))
                    for b in directs if b.settings.get("paper_kind") == "supercritical"
                    and not len(b)]
            if not why and any(b.settings.get("paper_kind") == "supercritical"
                               for b in directs):
                why = ["the rotating-wave-started backbone does not pass this amplitude"]
            row["why"] = "; ".join(why) or "not computed"
            rows.append(row)
            continue
        d = deflection_at(br, i)
        row.update(F=d.F, span=d.phase_span, mid=d.amplitude_mid, top=d.amplitude_span,
                   H=int(br.points[i].data["harmonics"]), branch=br.name, index=i)
        # another solution at the same (V, A/L): the fixed-amplitude branch from V = 0
        for other in directs:
            if (other is br or other.settings.get("paper_kind") != "fig8"
                    or other.settings["paper_level"] != a or not len(other)):
                continue
            n = continuous_length(other)
            j = np.flatnonzero(np.abs(other.column("lam")[:n] - v) <= 1e-10)
            if j.size and abs(other.points[int(j[0])].data["F"] / d.F - 1) > 1e-6:
                q = other.points[int(j[0])].data
                row["other"] = (f"fixed-A continuation from V = 0 passes here at F = "
                                f"{q['F']:.4f} (H = {int(q['harmonics'])})")
        rows.append(row)
    return rows


def assemble(plan: Plan, system, surf: Surface, directs: list, seconds: dict) -> ModelResult:
    """Comparisons and Fig. 9 rows of a computed (or re-read) surface and its directs."""
    sus = suspects(surf)
    good = plausible(surf, sus)
    rows7, rows8 = [], []
    for br in directs:
        kind = br.settings.get("paper_kind")
        if not len(br) or kind not in ("fig7", "fig8"):
            continue
        lev = br.settings["paper_level"]
        if kind == "fig7":
            rows = compare_level(good.frequency_level(lev), br, "amplitude")
            rows7.extend((lev, *r) for r in rows)
        else:
            rows = compare_level(good.amplitude_level(lev), br, "F")
            rows8.extend((lev, *r) for r in rows)
    fig9 = fig9_rows(good, directs, surf.refusals)
    return ModelResult(plan, system, surf, good, sus, directs,
                       np.array(rows7, float).reshape(-1, 7),
                       np.array(rows8, float).reshape(-1, 7), fig9, seconds)


def compute_surface(plan: Plan, system, runner=None, log: Callable[[str], None] | None = None
                    ) -> tuple[Surface, float]:
    """The backbones of a plan (``runner``: e.g. ``ctx.runner(...)``); ``(surface, s)``."""
    fig9_amps = {a for _, amps in FIG9 for a in amps}
    t0 = time.perf_counter()
    surf = surface(system, plan.grid(), (0.0, AMPLITUDE_MAX),
                   frequencies=sorted({f for f, _ in plan.fig7}),
                   amplitudes=sorted(set(plan.fig8) | fig9_amps | {AMPLITUDE_MAX}),
                   name=plan.label, runner=runner, **plan.backbone_kwargs())
    dt = time.perf_counter() - t0
    surf.settings["paper_mode"] = plan.mode
    if log:
        log(f"surfaces: {plan.label}: {len(surf)} backbones in {dt:.1f} s")
        for v, why in surf.refusals.items():
            log(f"surfaces: {plan.label}: V = {v:g}: no branch: {why}")
    return surf, dt


def compute(plan: Plan, *, runner=None, execution: dict | None = None,
            log: Callable[[str], None] | None = None) -> ModelResult:
    """The whole surface part of one model (backbones, then the direct continuations)."""
    system = plan.system()
    surf, t_s = compute_surface(plan, system, runner, log)
    t0 = time.perf_counter()
    directs = run_directs(tasks(plan, system), execution)
    return assemble(plan, system, surf, directs,
                    {"surface": t_s, "directs": time.perf_counter() - t0})


def from_archive(tables: dict, label: str, prefix: str = "") -> ModelResult:
    """The :class:`ModelResult` of ``label`` from an archive read with ``contband.load``.

    The archive holds the surface (its index and backbones) and the direct branches
    (``<label>:fig7:...``, ...) as written by ``studies/surface_*/run.py``, or by
    ``contband reproduce`` with ``prefix="surfaces:"`` (it prefixes every section branch
    with the section's name); comparisons and Fig. 9 rows are recomputed from them.
    """
    tab = Surface.from_tables(tables, prefix + label)
    plan = plans(tab.settings.get("paper_mode") or "full")[label]
    surf = Surface(tab.velocities, [t.to_branch() for t in tab.branches], tab.settings)
    directs = [t.to_branch() for n, t in tables.items()
               if n.startswith(f"{prefix}{label}:") and "paper_kind" in t.settings]
    return assemble(plan, plan.system(), surf, directs, {})


# -- comparisons and numbers ----------------------------------------------------------------
def agreement(rows: np.ndarray) -> dict:
    """Summary of comparison rows ``(V, level, direct, diff, H level, H direct)``.

    ``same``: equal H and the same solution (relative difference <= :data:`SAME_SHEET`):
    the exactness of the level sets; ``sheet``: equal H, another solution (after a fold or
    a branch point the direct branch is on another sheet of the multivalued surface);
    ``other_h``: different H (the truncation error of the smaller count). Each entry is
    ``(n, max |diff|, max relative)``.
    """
    out = {}
    if not rows.size:
        return out
    rel = np.abs(rows[:, 3] / rows[:, 1])
    same = rows[:, 4] == rows[:, 5]
    on = same & (rel <= SAME_SHEET)
    for key, m in (("same", on), ("sheet", same & ~on), ("other_h", ~same)):
        if m.any():
            out[key] = (int(m.sum()), float(np.abs(rows[m, 3]).max()), float(rel[m].max()),
                        float(rel[m].min()))
    return out


def minimum_speed(br: Branch) -> tuple[float, float] | None:
    """``(V, F)`` where F is smallest along a fixed-amplitude branch (parabola through 3 points).

    Only the part from the start up to the first fold in V (and before any jump) counts;
    ``None`` when the smallest F is at an end of that part, or the part does not reach the
    linear critical speed V = 1 (a local minimum on a branch folding back at low V is not
    a critical speed).
    """
    n = continuous_length(br)
    folds = [i for i, p in enumerate(br.points[:n]) if p.label == "LP"]
    n = folds[0] + 1 if folds else n  # the curve from V0 up to its first fold in V
    lam, f = br.column("lam")[:n], br.column("F")[:n]
    if lam.size < 3 or int(np.argmin(f)) in (0, lam.size - 1) or lam.max() < 1.0:
        return None  # no interior minimum, or the part does not pass the linear critical V
    i = int(np.argmin(f))
    x, y = lam[i - 1:i + 2], f[i - 1:i + 2]
    if len(set(x)) < 3:
        return float(lam[i]), float(f[i])
    c = np.polyfit(x, y, 2)
    if c[0] <= 0:
        return float(lam[i]), float(f[i])
    xm = float(np.clip(-c[1] / (2 * c[0]), x.min(), x.max()))
    return xm, float(np.polyval(c, xm))


def _at(br: Branch, v: float) -> float:
    """F of the located point of ``br`` at speed ``v`` (NaN if none)."""
    if not len(br):
        return math.nan
    j = np.flatnonzero(np.abs(br.column("lam") - v) <= 1e-10)
    return float(br.column("F")[j[0]]) if j.size else math.nan


def _h_range(branches) -> tuple[int, int] | None:
    hs = [br.column("harmonics") for br in branches if len(br)]
    if not hs:
        return None
    h = np.concatenate(hs)
    return int(h.min()), int(h.max())


# -- figures --------------------------------------------------------------------------------
def draw(results: dict[str, ModelResult], save: Callable[[Any, str], str]) -> list[tuple]:
    """Figs. 6-9 and the surface contours of ``{"vacuum": ..., "air": ...}``.

    ``save(axes, name)`` writes a figure (``ctx.figure``, or ``save_figure`` in a study);
    returns ``[(name, caption), ...]``.
    """
    from contband.plotting import (
        new_axes,
        plot_deflection,
        plot_deflection_map,
        plot_surface_contour,
    )

    labels = [k for k in ("vacuum", "air") if k in results]
    out = [_fig6(results, labels, save), _fig7(results, labels, save),
           _fig8(results, labels, save)]
    for lab in labels:
        out += _fig9_figures(results[lab], save, new_axes, plot_deflection, plot_deflection_map)
    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        if len(results[lab].good) > 1:
            plot_surface_contour(results[lab].good, ax=ax)
        ax.set_title(f"The surface in {lab}: contours of F over speed and amplitude",
                     fontsize=9)
    out.append((save(axes, "surface_contours.png"),
                "The surface: contours of F over (V, A/L) on the primary sheet (each contour "
                "is a Fig. 7 curve); speeds without a backbone are gaps."))
    return out


def _fig6(results, labels, save):
    from contband.plotting import (
        new_axes,
        plot_backbones,
        plot_branch,
        special_handles,
        style_handles,
    )

    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        r = results[lab]
        marks = [(row["V"], row["index"]) for row in r.fig9 if row["source"] == "backbone"]
        plot_backbones(r.good, ax=ax, marks=marks)
        styles = [("backbone from the linear limit (colour: V)", {"ls": "-"}),
                  ("a point of Fig. 9", {"ls": "", "marker": "o", "mfc": "none",
                                          "color": "k"})]
        for br in r.kind("supercritical"):
            if len(br):
                v = br.settings["paper_window"][0]
                plot_branch(br, "F", "amplitude", ax=ax, color="k", lw=1.2, ls="-.",
                            annotate=False)
                entry = (f"V = {v:g}: branch started from the rotating wave",
                         {"ls": "-.", "color": "k"})
                if entry[0] not in [t for t, _ in styles]:
                    styles.append(entry)
                for row in r.fig9:
                    if row.get("branch") == br.name:
                        ax.plot(row["F"], row["A"], "o", mfc="none", color="k", ms=7)
        h, n = style_handles(styles)
        hs, ns = special_handles([b for b in r.kind("supercritical") if len(b)])  # LP, BP
        ax.legend(h + hs, n + ns, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  ncol=2)
        ax.set_title(f"Fig. 6, {lab}: amplitude against frequency at fixed speed", fontsize=9)
    return (save(axes, "fig6_backbones.png"),
            "Fig. 6: backbones A/L(F) at fixed V (colour bar), vacuum and air; circles: the "
            "points of Fig. 9; refused or suspect speeds are not drawn (see the table).")


def _fig7(results, labels, save):
    from contband.plotting import new_axes, plot_level_sets

    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        r = results[lab]
        freqs = sorted({f for f, _ in r.plan.fig7})
        plot_level_sets(r.good, "F", freqs, ax=ax,
                        direct=[(b.settings["paper_level"], _prefix(b)) for b in r.kind("fig7")])
        ax.set_title(f"Fig. 7, {lab}: amplitude against speed at fixed frequency", fontsize=9)
    return (save(axes, "fig7_fixed_frequency.png"),
            "Fig. 7: A/L against V at fixed F; lines with dots: level sets of the surface "
            "(joined between neighbouring speeds only), dashed: direct continuation in V at "
            "fixed F, in the same colour.")


def _fig8(results, labels, save):
    from contband.plotting import colorbar, new_axes, plot_level_sets, style_handles, value_colors

    amps = sorted({a for lab in labels for a in results[lab].plan.fig8} | {AMPLITUDE_MAX})
    ax = new_axes(figsize=(8, 5.2))
    cl, sm = value_colors(amps)
    colors = dict(zip(amps, cl))
    for lab, lw in (("air", 2.4), ("vacuum", 0.9)):
        if lab in results:
            plot_level_sets(results[lab].good, "amplitude", amps, ax=ax, label=lab, lw=lw,
                            colors=colors, legend=False,
                            direct=[(b.settings["paper_level"], _prefix(b))
                                    for b in results[lab].kind("fig8")])
    colorbar(ax, sm, "A/L")
    h, n = style_handles([("air: level set of the surface", {"lw": 2.4, "marker": "."}),
                          ("vacuum: level set of the surface", {"lw": 0.9, "marker": "."}),
                          ("direct continuation in V at fixed A/L (it may fold back in V)",
                           {"ls": "--", "lw": 1.2})])
    ax.legend(h, n, fontsize=7)
    ax.set_title("Fig. 8: frequency against speed at fixed amplitude, air (thick) and "
                 "vacuum (thin)", fontsize=9)
    return (save(ax, "fig8_fixed_amplitude.png"),
            "Fig. 8: F against V at fixed A/L (colour bar), air thick and vacuum thin (level "
            "sets of the surfaces), direct fixed-amplitude continuations dashed; a direct "
            "branch that folds back in V draws a loop.")


def _fig9_figures(r: ModelResult, save, new_axes, plot_deflection, plot_deflection_map):
    """Snapshots (larger amplitude dashed, as in [KL09]) and x-t maps of the Fig. 9 points."""
    lab = r.plan.label
    snaps = new_axes(figsize=(11, 7.5), ncols=2, nrows=2).ravel()
    maps = new_axes(figsize=(15, 6), ncols=4, nrows=2)
    for k, (v, _) in enumerate(FIG9):
        ax = snaps[k]
        mine = [row for row in r.fig9 if row["V"] == v]
        for j, row in enumerate(mine):
            m = maps[j, k]
            if "F" not in row:
                ax.text(0.03, 0.92 - 0.08 * j, f"A/L = {row['A']:g}: no branch",
                        transform=ax.transAxes, fontsize=8)
                m.set_axis_off()
                continue
            br = next(b for b in [*r.surface.branches, *r.directs] if b.name == row["branch"])
            d = deflection_at(br, row["index"])
            plot_deflection(d, ax, style="--" if j else "-", color=f"C{j}",
                            label=f"A/L = {row['A']:g}: F = {d.F:.4f}, span "
                                  f"{d.phase_span:.2f} rad")
            plot_deflection_map(d, m)
            m.set_title(f"V = {v:g}, A/L = {row['A']:g}", fontsize=8)
        ax.set_title(f"({'abcd'[k]}) V = {v:g}", fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    snaps[0].figure.suptitle(f"Fig. 9, {lab}: w(x, t) / max|w| at 8 phases of one period "
                             "(crests moving along x: travelling phase)", fontsize=10)
    maps[0, 0].figure.suptitle(f"Fig. 9, {lab}: w/L over x and t (inclined stripes: "
                               "travelling phase)", fontsize=10)
    return [(save(snaps, f"fig9_{lab}.png"),
             f"Fig. 9, {lab}: deflection snapshots over one period at V = 0, 0.6, 0.99 "
             "(A/L = 0.01 dashed, ~0 solid) and 1.4 (0.01 dashed, 0.0078 solid)."),
            (save(maps, f"fig9map_{lab}.png"),
             f"Fig. 9, {lab}: w(x, t) as x-t maps; a standing wave has vertical stripes, a "
             "travelling phase inclined ones.")]


# -- tables ---------------------------------------------------------------------------------
def backbone_table(results: dict[str, ModelResult]) -> str:
    """Per model and speed: points, F(A=0), F(A1), H max, status or why there is none."""
    rows = []
    for lab, r in results.items():
        for v, br in zip(r.surface.velocities, r.surface.branches):
            if not len(br):
                why = _first_line(br.settings.get("refusal", br.status.value))
                rows.append([lab, float(v), 0, "", "", "", f"no branch: {why}"])
                continue
            n = r.surface.window_length(br)
            f = br.column("F")
            status = br.status.name
            if float(v) in r.suspect:
                status = f"suspect, left out: {r.suspect[float(v)]}"
            rows.append([lab, float(v), len(br), float(f[0]), float(f[n - 1]),
                         int(br.column("harmonics").max()), status])
    return markdown_table(["model", "V", "points", "F(A=0)", f"F(A/L={AMPLITUDE_MAX:g})",
                           "H max", "status"], rows)


def comparison_table(results: dict[str, ModelResult]) -> str:
    """Every direct continuation against the surface's level set."""
    rows = []
    for lab, r in results.items():
        for br in r.kind("fig7") + r.kind("fig8"):
            kind = br.settings["paper_kind"]
            lev = br.settings["paper_level"]
            w = br.settings["paper_window"]
            what = (f"Fig. 7, F = {lev:g}" if kind == "fig7" else f"Fig. 8, A/L = {lev:g}")
            if not len(br):
                rows.append([lab, what, f"{w[0]:g}..{w[1]:g}", 0, "no branch: "
                             + _first_line(br.settings.get("refusal", "")), "", "", ""])
                continue
            lam = br.column("lam")
            col = "amplitude" if kind == "fig7" else "F"
            level = (r.good.frequency_level(lev) if kind == "fig7"
                     else r.good.amplitude_level(lev))
            s = agreement(compare_level(level, br, col))
            same = (f"{s['same'][0]} pts, max {s['same'][1]:.1e} ({s['same'][2]:.1e} rel.)"
                    if "same" in s else "-")
            rest = "; ".join(f"{'other sheet' if k == 'sheet' else 'other H'}: {s[k][0]} pts, "
                             f"{s[k][3]:.1e}..{s[k][2]:.1e} rel." for k in ("sheet", "other_h")
                             if k in s) or "-"
            held = "-"
            if kind == "fig8":
                held = f"{np.abs(br.column('amplitude') / lev - 1).max():.1e}"
            start = br.settings.get("start", "")
            span = f"V {lam.min():.3f}..{lam.max():.3f}" + (f", start {start}" if start else "")
            if _jump_text(br):
                span += f", {_jump_text(br)}"
            rows.append([lab, what, f"{w[0]:g}..{w[1]:g}", len(br),
                         f"{span}, H {int(br.column('harmonics').max())}, {br.status.name}",
                         same, rest, held])
    return markdown_table(["model", "level", "window", "points", "direct branch",
                           "same H, same solution (max diff)", "other", "A/L held (rel.)"],
                          rows)


def fig9_table(results: dict[str, ModelResult]) -> str:
    """The Fig. 9 points: F, phase span, mid-span and span-max amplitude, H, source."""
    rows = []
    for lab, r in results.items():
        for row in r.fig9:
            if "F" not in row:
                rows.append([lab, row["V"], row["A"], "", "", "", "", "", "",
                             f"no branch: {row['why']}"])
                continue
            src = row["source"] + (f"; {row['other']}" if "other" in row else "")
            rows.append([lab, row["V"], row["A"], row["F"], row["span"], row["mid"], row["top"],
                         row["top"] / row["mid"], row["H"], src])
    return markdown_table(["model", "V", "A/L", "F", "phase span [rad]", "mid-span A/L",
                           "span-max A/L", "max/mid", "H", "source"], rows)


# -- the section ----------------------------------------------------------------------------
def _settings(r: ModelResult) -> str:
    return f"{r.plan.label}: {model_text(r.system)}; {control_text(r.plan.control)}"


def tolerance_missed(results: dict) -> list[str]:
    """Where a backbone missed its accuracy contract: ``"<model> V = <speed>"``.

    Every backbone with a point flagged ``tolerance_met`` False: the surface's own
    backbones (at the surface's speeds) and the checks (at their window's speed).
    """
    out = []
    for r in results.values():
        pairs = [*zip(r.good.velocities, r.good.branches),
                 *((b.settings["paper_window"][0], b) for b in r.kind("check"))]
        out += [f"{r.plan.label} V = {float(v):g}" for v, b in pairs
                if len(b) and not all(p.data.get("tolerance_met", True) for p in b.points)]
    return out


def values(results: dict[str, ModelResult]) -> tuple[dict[str, Value], list[str]]:
    """The section's values (keys of :mod:`contband.paper.quotes`) and explanatory text."""
    vac, air = results["vacuum"], results["air"]
    both = f"{_settings(vac)} | {_settings(air)}"
    out, text = {}, []

    # Fig. 6: air / vacuum at the linear limit over the subcritical speeds
    ratios = []
    for v, br in zip(air.good.velocities, air.good.branches):
        if v < 1 and np.any(vac.good.velocities == v):
            ratios.append((float(v), br.column("F")[0] / vac.good.branch(v).column("F")[0]))
    if ratios:
        rv = np.array(ratios)
        r0 = dict(ratios).get(0.0, math.nan)
        # a stationary added mass mu (per unit string mass) gives F_air / F_vac =
        # 1 / sqrt(1 + mu (1 - V^2)): the ratio rises towards 1 at the critical speed
        mu = 1.0 / r0**2 - 1.0
        model = 1.0 / np.sqrt(1.0 + mu * (1.0 - rv[:, 0] ** 2))
        listed = ", ".join(f"{r:.3f} at V = {v:g}" for v, r in ratios)
        out["fig6_air_over_vacuum"] = Value(
            r0, both, f"not constant: {listed}; it follows a stationary added mass, "
            f"1/sqrt(1 + mu(1 - V^2)) with mu = {mu:.2f} from V = 0, to "
            f"{np.abs(rv[:, 1] / model - 1).max():.1%} (the paper's 'about one fifth' at V < 1); "
            "the value at V = 0 differs from 0.2 through the fluid domain and mesh (see the "
            "domain section)",
            text=f"{rv[:, 1].min():.2f}–{rv[:, 1].max():.2f} (V = {rv[0, 0]:g}...{rv[-1, 0]:g}, "
                 "A/L = 0)")
    # Fig. 7: the frequency limit = the linear F(V = 0) in air
    f0 = float(air.good.branch(0.0).column("F")[0]) if np.any(air.good.velocities == 0) \
        else math.nan
    checks = []
    for br in air.kind("fig7"):
        if not len(br) or br.settings["paper_window"][0] != 0.0:
            continue
        lev, start = br.settings["paper_level"], br.settings.get("start")
        a0, v0 = br.column("amplitude")[0], br.column("lam")[0]
        where = (f"at V = 0 at A/L = {a0:.4f}" if start == "backbone"
                 else f"at A = 0 at V = {v0:.3f}")
        agree = "as expected" if (start == "backbone") == (lev > f0) else "NOT as expected"
        checks.append(f"F = {lev:g} ({'above' if lev > f0 else 'below'} it) starts {where}, "
                      f"{agree}")
    out["fig7_limit_F"] = Value(
        f0, _settings(air),
        "our linear F(V = 0) in air; the paper's 0.221 is its linear F(V = 0) (Fig. 2, 'about "
        "one fifth' of 1), ours differs through the domain and fluid mesh; verified: "
        + ("; ".join(checks) or "no direct fixed-F continuation from V = 0 in this mode"))
    text.append(
        "**Fig. 7 limit.** [KL09]: 'There is a limit on the frequency (F = 0.221) beyond which "
        "the lower amplitude ranges are not obtainable.' The paper does not say what 0.221 is; "
        "the backbones are hardening and the linear F falls with V below V = 1, so a fixed-F "
        "curve has a low-amplitude part only if F is below the largest subcritical linear "
        f"frequency, F(V = 0): here {f0:.4f} in air. The direct continuations confirm it: "
        + ("; ".join(checks) or "-") + ". Above V = 1 the linear F in air rises again "
        "steeply, so low amplitudes reappear there; the limit concerns V < 1.")
    # harmonics
    ctl, chk = air.plan.control, air.plan.check
    main_rng = _h_range([b for r in results.values() for b in r.good.branches])
    chk_rng = _h_range([b for r in results.values() for b in r.kind("check")])
    chk_v = sorted({(r.plan.label, b.settings["paper_window"][0]) for r in results.values()
                    for b in r.kind("check")})
    by_eps2 = main_rng if ctl.get("eps2") is not None else (
        chk_rng if chk.get("eps2") is not None else None)
    missed = tolerance_missed(results)
    parts = [f"{control_text(ctl)}: H {main_rng[0]}–{main_rng[1]} on the surfaces' backbones"
             if main_rng else ""]
    if chk_rng:
        parts.append(f"{control_text(chk)}: H {chk_rng[0]}–{chk_rng[1]} on the backbones at "
                     + ", ".join(f"{lab} V = {v:g}" for lab, v in chk_v))
    rng = by_eps2 or main_rng
    out["harmonics_range"] = Value(
        float(rng[1]) if rng else None, both,
        "; ".join(p for p in parts if p) + "; [KL09]: 4–32 with eps2 = 0.1"
        + (f"; points missing their tolerance on: {', '.join(sorted(set(missed)))}"
           if missed else ""),
        text=f"{rng[0]}–{rng[1]}" if rng else "none")
    # Fig. 8: the speed where F at fixed A/L is smallest
    stmt, v_air = [], None
    for a in sorted({br.settings["paper_level"] for r in results.values()
                     for br in r.kind("fig8")}):
        bits = []
        for r in (air, vac):
            br = next((b for b in r.kind("fig8") if b.settings["paper_level"] == a), None)
            m = minimum_speed(br) if br is not None and len(br) else None
            if m is not None:
                f1 = _at(_prefix(br), 1.0)
                bits.append(f"{r.plan.label} V = {m[0]:.3f} (F = {m[1]:.4f}"
                            + (f", F(V=1) = {f1:.4f}" if math.isfinite(f1) else "") + ")")
                if r is air and a == FIG8_CRITICAL:
                    v_air = m[0]
                continue
            why = "no direct continuation at this level"
            if br is not None and len(br):
                n = continuous_length(br)
                folds = [i for i, p in enumerate(br.points[:n]) if p.label == "LP"]
                end = "folds" if folds else "jumps" if n < len(br) else "ends"
                n = folds[0] + 1 if folds else n
                why = (f"the direct branch {end} at V = {br.column('lam')[n - 1]:.3f} "
                       f"(F = {br.column('F')[n - 1]:.4f}) before a minimum past V = 1")
            lv, lf = r.good.amplitude_level(a).primary()
            if lf.size:
                k = int(np.argmin(lf))
                edge = ", the last speed with a backbone" if k == lf.size - 1 else ""
                bits.append(f"{r.plan.label} V = {lv[k]:g} on the grid{edge} (F = {lf[k]:.4f};"
                            f" {why})")
            else:
                bits.append(f"{r.plan.label}: {why}")
        if bits:
            stmt.append(f"A/L = {a:g}: " + ", ".join(bits))
    out["fig8_critical_speed"] = Value(
        v_air, both, f"value: air at A/L = {FIG8_CRITICAL:g}; the speed of the smallest F at "
        "fixed amplitude (the nonlinear critical speed) against V = 1 in the linear limit; "
        "the paper states the trend only ('increases slightly due to the combined effect of "
        "the surrounding air and the geometrical nonlinearity')",
        text="; ".join(stmt) or "no fixed-amplitude branch")
    # Fig. 9: phase spans
    spans = []
    for r in (air, vac):
        bits = []
        for v, _ in FIG9:
            rr = [row for row in r.fig9 if row["V"] == v]
            s = " → ".join(f"{row['span']:.2f}" if "span" in row else "none" for row in rr)
            bits.append(f"V = {v:g}: {s}")
        spans.append(f"{r.plan.label}: " + ", ".join(bits))
    flag = _air_phase_flag(vac, air)
    out["fig9_phase"] = Value(
        None, both, "phase span of the first harmonic over the interior nodes, small → large "
        "amplitude (V = 1.4: 0.0078 → 0.01); the linear travelling wave gives "
        "pi V (1 - 2/n_e) in vacuum" + (f"; {flag}" if flag else ""),
        text="; ".join(spans) + " rad")
    if flag:
        text.append(f"**Fig. 9 in air.** [KL09]: 'The modes do not change so much on account "
                    f"of the surrounding air at subcritical velocities'. Not so here: {flag}.")
    return out, text


def _air_phase_flag(vac: ModelResult, air: ModelResult, v: float = 0.6) -> str:
    r"""The air's effect on the travelling phase at ``v``, against first principles.

    Removing the first derivative of :math:`m(1+\mu)w_{tt} + 2mvw_{xt} - T(1-V^2)w_{xx}`
    by :math:`w = e^{i\beta x}\psi` gives :math:`\beta L = \pi V F/(1 - V^2)`: the
    phase span is proportional to F, so a stationary added mass divides it by
    :math:`F_{vac}/F_{air}`.
    """
    rows = {}
    for r in (vac, air):
        row = next((x for x in r.fig9 if x["V"] == v and "span" in x), None)
        if row is None:
            return ""
        rows[r.plan.label] = row
    sv, sa = rows["vacuum"]["span"], rows["air"]["span"]
    fv, fa = rows["vacuum"]["F"], rows["air"]["F"]
    return (f"at V = {v:g}, A/L ≈ 0, the phase span is {sa:.2f} rad in air against {sv:.2f} "
            f"in vacuum (a factor {sv / sa:.2f}): the stationary air slows the travelling "
            f"phase by F_vac/F_air = {fv / fa:.2f} (βL = πV F/(1 - V²) for any stationary "
            "added mass), so the air does change the subcritical mode shapes")


def run(ctx) -> Section:
    """The section ``surfaces`` of ``contband reproduce``: Figs. 6-9 in vacuum and in air."""
    t0 = time.perf_counter()
    sec = Section("surfaces", "The amplitude-frequency-velocity surface, Figs. 6-9 (§4.3)")
    todo = plans(ctx.mode)
    systems = {lab: p.system() for lab, p in todo.items()}
    surfs, t_surf = {}, {}
    for lab, plan in todo.items():
        surfs[lab], t_surf[lab] = compute_surface(plan, systems[lab],
                                                  ctx.runner(f"surface_{lab}"), ctx.log)
    all_tasks = [t for lab, plan in todo.items() for t in tasks(plan, systems[lab])]
    ctx.log(f"surfaces: {len(all_tasks)} direct continuations")
    t1 = time.perf_counter()
    branches = run_directs(sorted(all_tasks, key=_cost, reverse=True), ctx.execution)
    t_dir = time.perf_counter() - t1
    results = {}
    for lab, plan in todo.items():
        mine = [b for b in branches if b.name.startswith(f"{lab}:")]
        results[lab] = assemble(plan, systems[lab], surfs[lab], mine,
                                {"surface": t_surf[lab], "directs": t_dir})
        for v, why in results[lab].suspect.items():
            ctx.log(f"surfaces: {lab}: V = {v:g}: suspect backbone left out: {why}")
        for b in mine:
            if not len(b):
                ctx.log(f"surfaces: {b.name}: no branch: {b.settings.get('refusal', '')}")
    ctx.log(f"surfaces: direct continuations in {t_dir:.1f} s")
    # the backbones are in the archive's surface groups (ctx.runner); their index
    # branches make the surfaces readable with Surface.from_tables
    for lab, surf in surfs.items():
        surf.settings["group"] = f"surface_{lab}"
    sec.branches = [s.archive_branches()[0] for s in surfs.values()] + branches
    sec.values, text = values(results)
    sec.tables = [backbone_table(results), comparison_table(results), fig9_table(results)]
    sec.figures = draw(results, ctx.figure)
    sec.text = _text(results) + text
    sec.data = {lab: {"fig7": r.fig7, "fig8": r.fig8, "fig9": r.fig9, "suspect": r.suspect,
                      "seconds": r.seconds} for lab, r in results.items()}
    sec.seconds = time.perf_counter() - t0
    return sec


#: Relative cost of the direct tasks, for ordering them longest first.
_COST = {"fig8": 3, "supercritical": 2, "fig7": 1, "check": 1}


def _cost(task) -> tuple:
    kw = task[1]
    return (_COST[kw["kind"]], kw["system"].name == "band", kw["level"])


def _text(results: dict[str, ModelResult]) -> list[str]:
    vac, air = results["vacuum"], results["air"]
    out = [
        f"Both surfaces are one backbone per speed ({len(vac.surface)} speeds; "
        f"{model_text(vac.system)} in vacuum, {model_text(air.system)} in air; "
        f"{control_text(air.plan.control)}), each from the linear limit to A/L = "
        f"{AMPLITUDE_MAX:g}. Fig. 6 draws them; Figs. 7 and 8 are their level sets at fixed F "
        "and fixed A/L (exact where the level was located on every backbone) and, dashed, "
        "the same curves computed directly by continuation in V. The first table lists every "
        "backbone; where the model has no free vibration of the fundamental it says why.",
    ]
    for r in (vac, air):
        s7, s8 = agreement(r.fig7[:, 1:]), agreement(r.fig8[:, 1:])
        held = [np.abs(b.column("amplitude") / b.settings["paper_level"] - 1).max()
                for b in r.kind("fig8") if len(b)]
        out.append(
            f"**{r.plan.label}: level sets against direct continuation.** Fig. 7: "
            + (f"{s7['same'][0]} points at equal H on the same solution agree to "
               f"{s7['same'][1]:.1e} in A/L" if "same" in s7 else "no common point")
            + "; Fig. 8: "
            + (f"{s8['same'][0]} points agree to {s8['same'][2]:.1e} relative in F"
               if "same" in s8 else "no common point")
            + (f", and the fixed-amplitude branches hold the requested amplitude to "
               f"{max(held):.1e}" if held else "")
            + ". Rows at another H (the adaptive count is a path history) or on another "
            "sheet of the multivalued surface (after a fold of the direct branch) are "
            "counted separately in the second table; they are not errors of either method.")
    sus = [f"{r.plan.label} V = {v:g}" for r in (vac, air) for v in r.suspect]
    out.append(
        f"**Guard.** A backbone whose F leaves (0, {F_SUSPECT:g}] inside the amplitude window "
        "is not the fundamental's (this caught the spurious supercritical starts before the "
        "physical mode was followed above V = 1); nor is one that uses up its points without "
        "ending (it wanders through branch points), and one with a quarter of its points "
        "above the harmonic tolerance at the largest count is not converged in H. "
        + (f"It triggered at {', '.join(sus)}: left out of the figures and level sets, see "
           "the first table." if sus else "It did not trigger."))
    out.append(
        "**Fig. 9.** The deflection w(x, t) over one period at the paper's points: snapshots "
        "(crests moving along x show the travelling phase) and x-t maps (inclined stripes). "
        "The phase span is max - min of the unwrapped phase of the first harmonic over the "
        "interior nodes: 0 for a standing wave. At V = 1.4 in air the linear fundamental is "
        "lost on this mesh, so the points come from the finite-amplitude branch started from "
        "the rotating wave (the linear air mode at the tension raised by the amplitude).")
    return out
