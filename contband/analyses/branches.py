"""Backbone branches that other analyses start from, and two half-branches made one.

* :func:`linear_backbone`: a linear mode (:func:`~contband.analyses.starts.linear_start`),
  the backbone problem, the amplitude events and the tracer: the body of
  :func:`~contband.analyses.backbone.backbone` and the start of the parameter
  continuations at a fixed amplitude or frequency (:func:`backbone_start`);
* :func:`backbone_from_point`: any free-vibration point continued in amplitude both ways
  (the supercritical backbones);
* :func:`join`: one branch from two traced from the same start in opposite directions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from contband._core.errors import NoSolutionError, ParameterError
from contband._core.status import Status
from contband.analyses._common import (
    check_memory,
    check_range,
    control_settings,
    controlled,
    harmonic_control,
    resolve_step,
)
from contband.analyses.events import amplitude_event, amplitude_range_events, frequency_event
from contband.analyses.limits import Limits
from contband.analyses.problems import Backbone
from contband.analyses.starts import linear_start
from contband.analyses.tracer import HarmonicControl, point_data, trace
from contband.continuation.branch import Branch, Point
from contband.continuation.options import NewtonOptions, StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System


def _linear_limit_point(problem: Backbone, u0: np.ndarray) -> Point:
    """The exact linear limit ``A = 0`` as the first point of a backbone."""
    lin = Point(u0.copy(), -math.inf, np.zeros(u0.size + 1), label="")
    lin.data.update(point_data(problem, Point(u0, 0.0, lin.tangent)))
    lin.data.update(amplitude=0.0, epsilon2=0.0, error_estimate=0.0, linear_limit=True,
                    _x=np.zeros_like(lin.data["_x"]))
    if "amplitude_span" in lin.data:
        lin.data["amplitude_span"] = 0.0
    return lin


def linear_backbone(system: System, a0: float, a1: float, *, control: HarmonicControl,
                    limits: Limits, mode: int = 1, ref_dof: int | None = None,
                    continuer="palc", step: StepOptions | None = None,
                    max_points: int | None = None, newton: NewtonOptions | None = None,
                    progress=None, name: str = "backbone", report_at=(),
                    report_at_frequency=(), stability: bool = False, sink=None) -> Branch:
    """The backbone of linear mode ``mode`` from ``a0`` (``0``: the linear limit) to ``a1``.

    Arguments checked by the caller, as :func:`~contband.analyses.backbone.backbone`
    documents them.
    """
    ref = system.amplitude_dof() if ref_dof is None else ref_dof
    check_memory(system, control)
    free = system.with_params(force=0.0) if "force" in system.p else system
    scale = free.amplitude_scale()
    hb = HarmonicBalance(free, control.h_start)
    try:
        u0, omega0 = linear_start(free, mode, control.h_start, ref, ref_dof is not None)
    except NoSolutionError as exc:
        if "velocity" in system.p and system.p["velocity"] > 1.0 and hasattr(
                system, "static_added_mass"):
            raise NoSolutionError(
                f"{exc}; a finite-amplitude branch may exist: start it with "
                "start='rotating_wave' (CLI: --start rotating-wave)") from None
        raise
    problem = Backbone(hb, ref, omega0)
    a_start = (a0 if a0 > 0 else 1e-3 * a1) * scale
    first_points = [_linear_limit_point(problem, u0)] if a0 == 0 else []
    step = resolve_step(step, max_points, "backbone")
    events = amplitude_range_events(free.n_dof, ref, scale, a_start, a1, report_at)
    events += [frequency_event(free.frequency_scale(), float(f)) for f in report_at_frequency]
    branch = trace(problem, u0, math.log(a_start), control=control, continuer=continuer,
                   step=step, newton=newton, events=events, direction=1.0,
                   progress=progress, name=name, first_points=first_points,
                   stability=stability, sink=sink, limits=limits)
    branch.settings.update(analysis="backbone", mode=mode, ref_dof=ref,
                           amplitude_range=(a0, a1), **control_settings(control))
    return branch


def backbone_start(system: System, amplitude: float, *, harmonics, tol, eps2, h_range,
                   mode: int, newton, report_at_frequency=()) -> Branch:
    """The backbone of ``mode`` from the linear limit up to ``amplitude``.

    With the defaults of :func:`~contband.analyses.backbone.backbone`: the start of a
    parameter continuation at a fixed amplitude or frequency.
    """
    control, max_seconds = controlled(harmonics, eps2, h_range, tol)
    return linear_backbone(system, 0.0, amplitude, control=control, newton=newton,
                           limits=Limits(max_seconds=max_seconds, resonance="end", mode=mode),
                           mode=mode,
                           report_at_frequency=report_at_frequency)


def backbone_from_point(branch: Branch, amplitude: tuple[float, float], *, index: int = -1,
                        harmonics=None, eps2: float | None = None,
                        h_range: tuple[int, int] = (4, 32), step: StepOptions | None = None,
                        newton: NewtonOptions | None = None, max_points: int | None = None,
                        progress=None, name: str = "backbone", report_at=(),
                        tol: float | None = None, limits: Limits | None = None) -> Branch:
    """Continue the free-vibration point ``branch.points[index]`` in amplitude, both ways.

    ``branch`` is a fixed-amplitude parameter continuation (or a backbone); its system at
    that point (e.g. the air density reached by
    :func:`~contband.analyses.homotopy.air_density_homotopy`) is kept. The branch is traced
    from the point down to ``amplitude[0]`` and up to ``amplitude[1]`` (or until it ends:
    a fold, F -> 0, a failed step) and joined, ordered by increasing arclength from the
    lower end. ``harmonics`` defaults to the point's count (fixed); ``"auto"`` adapts it
    to ``tol`` from the point's count on.
    """
    a0, a1 = check_range("amplitude", amplitude, positive=True)
    holder = branch.context.get("holder")
    if holder is None:
        raise ParameterError("the branch has no continuation context (read from a file?)")
    point = branch.points[index]
    h_pt = int(point.data["harmonics"])
    prob = holder["by_size"].get(point.u.size) or holder["problem"]
    hb = prob.hb_at(point.lam).resize(h_pt)
    a_pt = float(getattr(prob, "amplitude", math.exp(point.lam)))
    control = harmonic_control(h_pt if harmonics is None else harmonics, eps2, h_range, tol)
    if control.adaptive:  # adapted from the point's own count on
        control = dataclasses.replace(control, h_start=min(max(h_pt, control.h_min),
                                                           control.h_max))
    if control.h_start != h_pt:
        hb = hb.resize(control.h_start)
    problem = Backbone(hb, prob.ref_dof, float(point.data["frequency"]))
    u0 = prob.resize_unknowns(point.u, control.h_start)
    system = hb.system
    scale = system.amplitude_scale()
    step = resolve_step(step or StepOptions(ds=0.05, ds_min=1e-7, ds_max=0.2, max_points=300),
                        max_points, "backbone")
    events = [amplitude_event(system.n_dof, prob.ref_dof, scale, a1, "EP"),
              amplitude_event(system.n_dof, prob.ref_dof, scale, a0, "EP",
                              end_status=Status.REACHED_END)]
    events += [amplitude_event(system.n_dof, prob.ref_dof, scale, float(a), "UZ",
                               terminal=False) for a in report_at]
    parts = []
    for direction in (-1.0, 1.0):
        parts.append(trace(problem, u0.copy(), math.log(a_pt), control=control, step=step,
                           newton=newton, events=events, direction=direction,
                           progress=progress, name=name, limits=limits))
    out = join(parts[0], parts[1])
    out.settings.update(analysis="backbone", started_from=branch.name,
                        start=dict(amplitude=a_pt, frequency=float(point.data["frequency"]),
                                   **{k: float(v) for k, v in system.p.items()
                                      if k in ("velocity", "air_density")}),
                        ends=[p.status.name for p in parts], amplitude_range=(a0, a1),
                        **control_settings(control))
    return out


def join(back: Branch, fwd: Branch) -> Branch:
    """One branch from two traced from the same start in opposite directions.

    The backward part is reversed (arclength negated, tangents flipped) and the
    duplicate start point dropped; the branch succeeds when both parts did.
    """
    points = []
    for p in reversed(back.points[1:]):
        p.s, p.tangent = -p.s, -p.tangent
        points.append(p)
    out = Branch(points=points + fwd.points, name=fwd.name, settings=dict(fwd.settings),
                 context=fwd.context)
    out.status = back.status if fwd.success else fwd.status
    if not back.success and back.settings.get("reason"):  # the other leg's end, said too
        own = out.settings.get("reason")
        if fwd.success:
            out.settings["reason"] = back.settings["reason"]
        else:
            out.settings["reason"] = (f"{own or fwd.status.value}; the other way from the "
                                      f"start: {back.status.name}, {back.settings['reason']}")
        for key in ("go_on", "resonance", "end_rule"):
            if key in back.settings and (fwd.success or key not in out.settings):
                out.settings[key] = back.settings[key]
    counters = [b.settings.get("counters", {}) for b in (back, fwd)]
    out.settings["counters"] = {k: sum(c.get(k, 0) for c in counters) for k in counters[1]}
    issues = back.issues + fwd.issues  # what the events could not do, both parts
    if issues:
        out.settings["issues"] = issues
    return out
