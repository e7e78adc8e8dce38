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

:func:`run` is the section of ``contband reproduce``;
:func:`~contband.paper.surfaces_compute.compute` is the same computation for one model
without a :class:`~contband.paper.context.Context` (used by ``studies/surface_*``),
:func:`~contband.paper.surfaces_compute.from_archive` rebuilds its result from an archive
and :func:`~contband.paper.surfaces_figures.draw` draws the figures for either.

The section is split by concept: :mod:`~contband.paper.surfaces_plan` (what is computed
in each mode), :mod:`~contband.paper.surfaces_compute` (the backbones, the direct
continuations and their comparison), :mod:`~contband.paper.surfaces_figures` (Figs. 6-9)
and :mod:`~contband.paper.surfaces_values` (tables, values, text); this module runs it and
keeps the names of all of them (their old import path).
"""

from __future__ import annotations

import time

from contband.paper.results import Section
from contband.paper.surfaces_compute import (  # noqa: F401 -- re-exported (old import path)
    ModelResult,
    agreement,
    assemble,
    compute,
    compute_surface,
    continuous_length,
    direct_task,
    fig9_points,
    fig9_rows,
    from_archive,
    minimum_speed,
    plausible,
    run_directs,
    suspects,
    tasks,
)
from contband.paper.surfaces_figures import draw
from contband.paper.surfaces_plan import (  # noqa: F401 -- re-exported (old import path)
    AMPLITUDE_MAX,
    F_SUSPECT,
    FIG7_AIR,
    FIG7_VACUUM,
    FIG8_CRITICAL,
    FIG9,
    GRID_DEFAULT,
    GRID_FULL,
    GRID_QUICK,
    SAME_SHEET,
    Plan,
    control_text,
    model_text,
    plans,
)
from contband.paper.surfaces_values import (  # noqa: F401 -- re-exported (old import path)
    backbone_table,
    comparison_table,
    fig9_table,
    section_text,
    tolerance_missed,
    values,
)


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
    sec.text = section_text(results) + text
    sec.data = {lab: {"fig7": r.fig7, "fig8": r.fig8, "fig9": r.fig9, "suspect": r.suspect,
                      "seconds": r.seconds} for lab, r in results.items()}
    sec.seconds = time.perf_counter() - t0
    return sec


#: Relative cost of the direct tasks, for ordering them longest first.
_COST = {"fig8": 3, "supercritical": 2, "fig7": 1, "check": 1}


def _cost(task) -> tuple:
    kw = task[1]
    return (_COST[kw["kind"]], kw["system"].name == "band", kw["level"])
