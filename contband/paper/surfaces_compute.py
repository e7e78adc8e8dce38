"""[KL09] §4.3, Figs. 6-9: the computation of the surfaces section, and its comparisons.

The backbones of a :class:`~contband.paper.surfaces_plan.Plan` over its speed grid
(:func:`compute_surface`), the direct continuations of Figs. 7 and 8, the rotating-wave
start and the harmonic checks (:func:`tasks`, run by :func:`run_directs`), the guard
against backbones that are not the fundamental's (:func:`suspects`), the level sets
compared with the direct branches and the Fig. 9 points (:func:`assemble`), a
:class:`ModelResult` per model, computed (:func:`compute`) or re-read from an archive
(:func:`from_archive`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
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
from contband.paper.surfaces_plan import (
    AMPLITUDE_MAX,
    F_SUSPECT,
    FIG9,
    SAME_SHEET,
    Plan,
    plans,
)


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
def first_line(why: str) -> str:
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
    wanders through branch points) or that ended in a cluster of branch points of
    resonances with modes of the mesh (``settings["end_rule"] == "cluster"``); one with a
    quarter or more of its points above the harmonic tolerance even at the largest count
    (not converged in H).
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
        elif getattr(br, "settings", {}).get("end_rule") == "cluster":
            out[float(v)] = (f"it ended in a cluster of branch points of resonances with "
                             f"modes of the mesh (after {n_bp} branch points; F from "
                             f"{f[0]:.4g} to {f.min():.4g} … {f.max():.4g}): it wanders, not "
                             "the fundamental's backbone")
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


def continuous_part(br: Branch) -> Branch:
    """``br`` up to :func:`continuous_length` (the same object if it does not jump)."""
    n = continuous_length(br)
    if n == len(br):
        return br
    return Branch(list(br.points[:n]), br.status, br.name, dict(br.settings))


def jump_text(br: Branch) -> str:
    """Where a continuation in V jumps to another solution, as text (``""``: it does not)."""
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
            why = [first_line(refusals[v])] if v in refusals else []
            why += ["rotating-wave start: " + first_line(b.settings.get("refusal", ""))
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


def frequency_at(br: Branch, v: float) -> float:
    """F of the located point of ``br`` at speed ``v`` (NaN if none)."""
    if not len(br):
        return math.nan
    j = np.flatnonzero(np.abs(br.column("lam") - v) <= 1e-10)
    return float(br.column("F")[j[0]]) if j.size else math.nan


def harmonic_range(branches) -> tuple[int, int] | None:
    """``(H min, H max)`` over the points of ``branches`` (``None``: no point)."""
    hs = [br.column("harmonics") for br in branches if len(br)]
    if not hs:
        return None
    h = np.concatenate(hs)
    return int(h.min()), int(h.max())
