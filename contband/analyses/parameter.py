"""A periodic solution traced in a system parameter: the three problems and their starts.

* ``frequency=``: forced response at a fixed drive (amplitude against V), started from
  the linearised response;
* ``amplitude=``: free vibration at a fixed amplitude ([KL09] Fig. 8, F against V),
  started from the backbone's point there;
* ``frequency=, free=True``: free vibration at a fixed frequency ([KL09] Fig. 7, A/L
  against V), started from the backbone's point at that frequency or the linear limit.

:func:`trace_in_parameter` composes a start, a problem, the events and the tracer, with
checked arguments: it is the body of
:func:`~contband.analyses.sweep.parameter_continuation` and of the homotopies
(:mod:`contband.analyses.homotopy`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from contband._core.errors import NoSolutionError, ParameterError
from contband._core.status import Status
from contband.analyses._common import control_settings, resolve_step
from contband.analyses.branches import backbone_start
from contband.analyses.events import amplitude_window_events, parameter_range_events
from contband.analyses.limits import Limits
from contband.analyses.problems import ForcedParameter, FreeFrequency, FreeParameter
from contband.analyses.starts import (
    linear_crossing,
    linear_guess,
    linear_limit,
    linear_start,
    response_scale,
)
from contband.analyses.tracer import HarmonicControl, trace
from contband.continuation._base import parameter_bound_event
from contband.continuation.branch import Branch
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System


def _free(system: System) -> System:
    return system.with_params(force=0.0) if "force" in system.p else system


def _hold(control: HarmonicControl, h: int) -> HarmonicControl:
    """The control from a start with ``h`` harmonics on."""
    return dataclasses.replace(control, h_start=max(h, control.h_min),
                               h_max=max(control.h_max, h))


def _forced(system, sys0, name, p0, p1, frequency, control, p_ref):
    """Forced response at fixed ``frequency``: problem and the linearised response."""
    hb = HarmonicBalance(sys0, control.h_start)
    # response size at both ends of the range (e.g. when the force itself is varied)
    hb1 = HarmonicBalance(system.with_params(**{name: p1}), control.h_start)
    x_ref = max(response_scale(hb, 0.9 * frequency, 1.1 * frequency),
                response_scale(hb1, 0.9 * frequency, 1.1 * frequency))
    return ForcedParameter(hb, name, frequency, x_ref, p_ref), linear_guess(hb, frequency)


def _at_amplitude(sys0, name, p0, amplitude, control, backbone_kw, p_ref):
    """Free vibration at fixed ``amplitude``: problem, the backbone's end point, control."""
    bb = backbone_start(sys0, amplitude, **backbone_kw)
    if not bb.success:
        raise ParameterError(
            f"the backbone at {name} = {p0} did not reach amplitude {amplitude}: "
            f"{bb.message}")
    last = bb.points[-1]
    h = int(last.data["harmonics"])
    control = _hold(control, h)
    free_sys = _free(sys0)
    hb = HarmonicBalance(free_sys, h)
    a = amplitude * free_sys.amplitude_scale()
    problem = FreeParameter(hb, name, a, free_sys.amplitude_dof(),
                            float(last.data["frequency"]), p_ref)
    # the backbone's shape is normalised by q_r(0) - mean = exp(lam); this problem's by
    # max|q_r| = a: the same motion x = exp(lam) psi = a psi'
    u0 = last.u.copy()
    u0[:hb.size] *= np.exp(last.lam) / a
    return problem, u0, control


def _free_frequency(sys0, name, values, omega, amplitude_max, control, backbone_kw,
                    continuer, step, newton):
    """Problem, guess and (for a linear-limit start) the first point of a Fig. 7 curve.

    Returns ``(problem, u0, start_point_or_None, control, "backbone" | "linear")``.
    """
    p0, p1 = values
    mode = backbone_kw["mode"]
    free = _free(sys0)
    scale = free.amplitude_scale()
    ref = free.amplitude_dof()
    p_ref = abs(p1 - p0)
    target = omega / free.frequency_scale()
    bb = backbone_start(sys0, amplitude_max, report_at_frequency=[target], **backbone_kw)
    hits = [p for _, p in bb.special("UZ")
            if abs(p.data["F"] - target) <= 1e-8 * target]
    if hits:
        hit = hits[0]
        h = int(hit.data["harmonics"])
        control = _hold(control, h)
        hb = HarmonicBalance(free, h)
        # the backbone's omega may be negative (the motion run backwards): keep its sign
        problem = FreeFrequency(hb, name, float(hit.u[-2]), ref, amplitude_max * scale, p_ref)
        u0 = hit.u.copy()
        u0[-2] = math.exp(hit.lam)  # [psi, omega, xi] -> [psi, a, xi]
        return problem, u0, None, control, "backbone"
    crossing = linear_crossing(free, name, p0, p1, omega, mode)
    if crossing is None:
        raise NoSolutionError(
            f"no free vibration of mode {mode} at F = {target:.6g}: the backbone at "
            f"{name} = {p0} does not reach it up to amplitude {amplitude_max}, and the "
            f"linear frequency does not pass it between {name} = {p0} and {p1}")
    p_guess, p_near = crossing
    near = free.with_params(**{name: p_near})
    u_lin, omega_lin = linear_start(near, mode, control.h_start, ref)
    hb = HarmonicBalance(free, control.h_start)
    problem = FreeFrequency(hb, name, math.copysign(omega, omega_lin), ref,
                            amplitude_max * scale, p_ref)
    u0 = u_lin.copy()
    u0[-2] = 0.0  # a = 0: the linear limit
    start = linear_limit(problem, u0, name, p_guess, target, continuer, step, newton)
    return problem, u0, start, control, "linear"


def trace_in_parameter(system: System, name: str, p0: float, p1: float, *,
                       control: HarmonicControl, backbone_kw: dict,
                       frequency: float | None = None, amplitude: float | None = None,
                       free: bool = False, amplitude_max: float | None = None,
                       report_at=(), continuer="palc", step=None, max_points=None,
                       newton=None, progress=None, branch_name: str | None = None,
                       stability: bool = False, sink=None,
                       max_seconds: float | None = None) -> Branch:
    """Continue in ``name`` from ``p0`` to ``p1``; arguments checked by the caller.

    ``backbone_kw`` (``harmonics``, ``tol``, ``eps2``, ``h_range``, ``mode``, ``newton``)
    sets the backbone that starts a free vibration.
    """
    par = system.parameter(name)
    sys0 = system.with_params(**{name: p0})
    p_ref = abs(p1 - p0)
    events, behind = parameter_range_events(par, p0, p1, report_at)
    step = resolve_step(step, max_points, "parameter")
    start, found = None, None
    if frequency is not None and free:
        fixed = "free_frequency"
        problem, u0, start, control, found = _free_frequency(
            sys0, name, (p0, p1), frequency, amplitude_max, control, backbone_kw,
            continuer, step, newton)
        events += amplitude_window_events(problem.hb.n_dof, problem.ref_dof,
                                          problem.hb.system.amplitude_scale(), amplitude_max)
        if found == "linear":  # the start lies inside the range: both ends are ends
            events = [e for e in events if e is not behind]
            if p0 not in (par.lower, par.upper):
                events.append(parameter_bound_event(p0))
        label = branch_name or f"{name}_at_free_frequency"
    elif frequency is not None:
        fixed = "frequency"
        problem, u0 = _forced(system, sys0, name, p0, p1, frequency, control, p_ref)
        label = branch_name or f"{name}_at_frequency"
    else:
        fixed = "amplitude"
        problem, u0, control = _at_amplitude(sys0, name, p0, amplitude, control,
                                             backbone_kw, p_ref)
        label = branch_name or f"{name}_at_amplitude"
    branch = trace(problem, u0, p0, control=control, continuer=continuer, step=step,
                   newton=newton, events=events, direction=1.0 if p1 > p0 else -1.0,
                   progress=progress, name=label, stability=stability, start=start,
                   sink=sink, limits=Limits(max_seconds=max_seconds,
                                            mode=backbone_kw["mode"]))
    ends = [p1, p0] if fixed == "free_frequency" and found == "linear" else [p1]
    if branch.status is Status.LEFT_DOMAIN and branch.points and any(
            branch.points[-1].lam == e for e in ends):
        branch.status = Status.REACHED_END  # the requested end is the domain's bound
    branch.settings.update(analysis="parameter", parameter=name, values=(p0, p1),
                           fixed=fixed,
                           fixed_value=frequency if frequency is not None else amplitude,
                           **control_settings(control))
    if fixed == "free_frequency":
        branch.settings.update(amplitude_max=amplitude_max, start=found)
    return branch
