"""Continuation in a named system parameter at fixed frequency or fixed amplitude.

Three problems, chosen by the keywords of :func:`parameter_continuation`:

==========================  ====================================  ==========================
keywords                    motion                                 [KL09]
==========================  ====================================  ==========================
``frequency=``              forced response at a fixed drive       (amplitude against V)
``amplitude=``              free vibration at a fixed amplitude    Fig. 8 (F against V)
``frequency=, free=True``   free vibration at a fixed frequency    Fig. 7 (A/L against V)
==========================  ====================================  ==========================
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings

import numpy as np

from contband._core import threads
from contband._core.checks import flag, integer, number, numbers_list, text
from contband._core.errors import ContbandError, NoSolutionError, ParameterError
from contband._core.status import Status
from contband.analyses._common import (
    check_arguments,
    check_memory,
    check_range,
    control_settings,
    controlled,
    resolve_step,
)
from contband.analyses.amplitude import peak
from contband.analyses.backbone import backbone, linear_start
from contband.analyses.limits import Limits
from contband.analyses.problems import ForcedParameter, FreeFrequency, FreeParameter
from contband.analyses.response import linear_guess, response_scale
from contband.analyses.tracer import make_continuer, trace
from contband.continuation._base import Event, parameter_bound_event
from contband.continuation.branch import Branch, Point
from contband.continuation.options import NewtonOptions, StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System

log = logging.getLogger("contband")

#: Parameter values scanned for the linear limit of a fixed-frequency free vibration.
LINEAR_SCAN = 16


@threads.managed
def parameter_continuation(
    system: System,
    name: str,
    values: tuple[float, float],
    *,
    frequency: float | None = None,
    amplitude: float | None = None,
    free: bool = False,
    amplitude_max: float | None = None,
    report_at=(),
    harmonics="auto",
    tol: float | None = None,
    eps2: float | None = None,
    h_range: tuple[int, int] = (4, 32),
    mode: int = 1,
    continuer="palc",
    step: StepOptions | None = None,
    newton: NewtonOptions | None = None,
    max_points: int | None = None,
    progress=None,
    branch_name: str | None = None,
    stability: bool = False,
    sink=None,
    h_max: int | None = None,
    max_seconds: float | None = None,
) -> Branch:
    """Continue periodic solutions in the system parameter ``name`` over ``values``.

    Exactly one of ``frequency`` and ``amplitude`` must be given:

    * ``frequency`` (angular, model units): forced response at fixed excitation
      frequency, e.g. amplitude against velocity at a given drive;
    * ``frequency`` with ``free=True``: **free** vibration at fixed frequency, the
      amplitude being an unknown (:class:`~contband.analyses.problems.FreeFrequency`;
      [KL09] Fig. 7: A/L against V at constant F). It needs ``amplitude_max``, the top of
      the amplitude window (non-dimensional): the branch ends when it leaves the window
      there, at either end of ``values`` or back at the linear limit (amplitude 0), all
      with ``success``. Start: the point of the backbone at ``values[0]`` (up to
      ``amplitude_max``) where its frequency first equals ``frequency``; if there is none,
      the linear limit, the first value between ``values[0]`` and ``values[1]`` where
      the linear frequency of mode ``mode`` equals ``frequency`` (scanned on
      ``LINEAR_SCAN`` intervals, then solved exactly), continued towards growing
      amplitude. :class:`~contband._core.errors.NoSolutionError` if neither exists;
    * ``amplitude`` (non-dimensional, as in :func:`backbone`): free vibration at fixed
      amplitude, e.g. frequency against velocity at A/L = 0.005 ([KL09] Fig. 8). Every
      point's reported amplitude (``point.data["amplitude"]``, :math:`\\max_t|q_r|`)
      equals ``amplitude`` to solver precision. A backbone at ``values[0]`` supplies the
      start point.

    The parameter must be in ``system.continuable``; its derivative is exact. The
    continuation never leaves the parameter's allowed range: a branch that reaches its
    bound ends there with ``Status.LEFT_DOMAIN``, keeping its points (e.g. a velocity
    sweep that turns back towards V < 0). ``report_at``: parameter values at which points
    are located exactly and labelled ``"UZ"``. ``harmonics``, ``tol`` and ``eps2`` are as
    for :func:`~contband.analyses.backbone.backbone`; the step defaults are
    ``contband.defaults("parameter")``. ``sink`` observes the tracer (see
    :func:`~contband.analyses.tracer.trace`). ``h_max`` and ``max_seconds`` are the
    harmonic and time budgets (``Status.MAX_HARMONICS``, ``Status.MAX_SECONDS``).
    """
    check_arguments(system=system, harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range,
                    mode=mode, continuer=continuer, step=step, newton=newton,
                    max_points=max_points, progress=progress, stability=stability, sink=sink)
    name = text("name", name)
    free = flag("free", free)
    if branch_name is not None:
        text("branch_name", branch_name)
    if (frequency is None) == (amplitude is None):
        raise ParameterError("give exactly one of frequency= and amplitude=")
    if amplitude_max is not None and not (free and frequency is not None):
        raise ParameterError("amplitude_max applies to free=True with frequency= only")
    if amplitude_max is not None:
        amplitude_max = number("amplitude_max", amplitude_max, positive=True)
    if free and frequency is None:
        raise ParameterError("free=True needs frequency= (free vibration at a fixed "
                             "frequency); at a fixed amplitude the vibration is free already")
    system.require_continuable(name)
    p0, p1 = check_range(name, values)
    par = system.parameter(name)
    p0, p1 = par.validate(p0), par.validate(p1)
    if frequency is not None:
        frequency = number("frequency", frequency, positive=True)
    else:
        amplitude = number("amplitude", amplitude, positive=True)
    mode = integer("mode", mode, 1)
    control, max_seconds = controlled(harmonics, eps2, h_range, tol, h_max, max_seconds)
    h_range = (control.h_min, control.h_max)
    report_at = [par.validate(v) for v in numbers_list("report_at", report_at)]
    check_memory(system, control)
    sys0 = system.with_params(**{name: p0})
    p_ref = abs(p1 - p0)
    behind = parameter_bound_event(p0 - math.copysign(0.5 * p_ref, p1 - p0),
                                   end_status=Status.LEFT_DOMAIN)
    # an end on the bound of the allowed range is reached by landing there (exactly)
    events = [behind] if p1 in (par.lower, par.upper) else [parameter_bound_event(p1), behind]
    events += [dataclasses.replace(parameter_bound_event(v, "UZ"), terminal=False)
               for v in report_at]
    step = resolve_step(step, max_points, "parameter")
    sign = 1.0 if p1 > p0 else -1.0
    start, found = None, None
    if frequency is not None and free:
        fixed = "free_frequency"
        if not frequency > 0:
            raise ParameterError(f"frequency must be > 0, got {frequency}")
        if amplitude_max is None or not amplitude_max > 0:
            raise ParameterError(
                f"a free-vibration continuation at fixed frequency needs amplitude_max > 0 "
                f"(the top of the amplitude window), got {amplitude_max}")
        problem, u0, start, control, found = _free_frequency_start(
            sys0, name, (p0, p1), frequency, amplitude_max, mode, control,
            dict(harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range, newton=newton),
            continuer, step, newton)
        scale = problem.hb.system.amplitude_scale()
        ref = problem.ref_dof
        nd = problem.hb.n_dof

        def reported(p: Point) -> float:
            psi = p.u[:-2].reshape(-1, nd)[:, ref]
            return peak(p.u[-2] * psi) / scale

        events += [Event("EP", lambda p: reported(p) - amplitude_max, terminal=True),
                   Event("EP", lambda p: float(p.u[-2]), terminal=True)]  # back at a = 0
        if found == "linear":  # the start lies inside the range: both ends are ends
            events = [e for e in events if e is not behind]
            if p0 not in (par.lower, par.upper):
                events.append(parameter_bound_event(p0))
        label = branch_name or f"{name}_at_free_frequency"
    elif frequency is not None:
        fixed = "frequency"
        if frequency <= 0:
            raise ParameterError(f"frequency must be > 0, got {frequency}")
        hb = HarmonicBalance(sys0, control.h_start)
        # response size at both ends of the range (e.g. when the force itself is varied)
        hb1 = HarmonicBalance(system.with_params(**{name: p1}), control.h_start)
        x_ref = max(response_scale(hb, 0.9 * frequency, 1.1 * frequency),
                    response_scale(hb1, 0.9 * frequency, 1.1 * frequency))
        problem = ForcedParameter(hb, name, frequency, x_ref, p_ref)
        u0 = linear_guess(hb, frequency)
        label = branch_name or f"{name}_at_frequency"
    else:
        fixed = "amplitude"
        if amplitude <= 0:
            raise ParameterError(f"amplitude must be > 0, got {amplitude}")
        bb = backbone(sys0, (0.0, amplitude), harmonics=harmonics, tol=tol, eps2=eps2,
                      h_range=h_range, mode=mode, newton=newton)
        if not bb.success:
            raise ParameterError(
                f"the backbone at {name} = {p0} did not reach amplitude {amplitude}: "
                f"{bb.message}")
        last = bb.points[-1]
        h = int(last.data["harmonics"])
        control = dataclasses.replace(control, h_start=max(h, control.h_min),
                                      h_max=max(control.h_max, h))
        free_sys = _free(sys0)
        hb = HarmonicBalance(free_sys, h)
        a = amplitude * free_sys.amplitude_scale()
        problem = FreeParameter(hb, name, a, free_sys.amplitude_dof(),
                                float(last.data["frequency"]), p_ref)
        # the backbone's shape is normalised by q_r(0) - mean = exp(lam); this problem's by
        # max|q_r| = a: the same motion x = exp(lam) psi = a psi'
        u0 = last.u.copy()
        u0[:hb.size] *= np.exp(last.lam) / a
        label = branch_name or f"{name}_at_amplitude"
    branch = trace(problem, u0, p0, control=control, continuer=continuer, step=step,
                   newton=newton, events=events, direction=sign, progress=progress,
                   name=label, stability=stability, start=start, sink=sink,
                   limits=Limits(max_seconds=max_seconds, mode=mode))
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


def _free(system: System) -> System:
    return system.with_params(force=0.0) if "force" in system.p else system


def _free_frequency_start(sys0, name, values, omega, amplitude_max, mode, control,
                          backbone_kw, continuer, step, newton):
    """Problem, guess and (for a linear-limit start) the first point of a Fig. 7 curve.

    Returns ``(problem, u0, start_point_or_None, control, "backbone" | "linear")``.
    """
    p0, p1 = values
    free = _free(sys0)
    scale = free.amplitude_scale()
    ref = free.amplitude_dof()
    p_ref = abs(p1 - p0)
    target = omega / free.frequency_scale()
    bb = backbone(sys0, (0.0, amplitude_max), mode=mode, report_at_frequency=[target],
                  **backbone_kw)
    hits = [p for _, p in bb.special("UZ")
            if abs(p.data["F"] - target) <= 1e-8 * target]
    if hits:
        hit = hits[0]
        h = int(hit.data["harmonics"])
        control = dataclasses.replace(control, h_start=max(h, control.h_min),
                                      h_max=max(control.h_max, h))
        hb = HarmonicBalance(free, h)
        # the backbone's omega may be negative (the motion run backwards): keep its sign
        problem = FreeFrequency(hb, name, float(hit.u[-2]), ref, amplitude_max * scale, p_ref)
        u0 = hit.u.copy()
        u0[-2] = math.exp(hit.lam)  # [psi, omega, xi] -> [psi, a, xi]
        return problem, u0, None, control, "backbone"
    crossing = _linear_crossing(free, name, p0, p1, omega, mode)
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
    # Newton on (psi, xi, p) at a = 0: the constraint row fixes a, the parameter is free
    cont = make_continuer(continuer, step, newton, [])
    n = problem.size
    w = np.asarray(problem.scale(u0), dtype=float)
    e_a = np.zeros(n + 1)
    e_a[hb.size] = 1.0
    z, it = cont._newton(problem, np.append(u0, p_guess), e_a, w)
    if z is None:
        raise NoSolutionError(
            f"the linear limit at F = {target:.6g} near {name} = {p_guess:.6g} did not converge")
    tangent, det = cont._tangent(problem, z[:n], z[-1], e_a / (w * w), w)
    start = Point(z[:n], float(z[-1]), tangent, 0.0, it, 0.0, det)
    log.info("linear limit of F = %.6g at %s = %.8g", target, name, z[-1])
    return problem, u0, start, control, "linear"


def _linear_crossing(free: System, name: str, p0: float, p1: float, omega: float,
                     mode: int):
    """First interval from ``p0`` where the linear ``|omega|`` of ``mode`` passes ``omega``.

    Returns ``(interpolated value, scanned value nearest to it)`` or None. Speeds where the
    linear mode does not exist (an error of the model) are skipped.
    """
    prev = None
    for p in np.linspace(p0, p1, LINEAR_SCAN + 1):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a search; the start is solved exactly
                w = abs(free.with_params(**{name: float(p)}).linear_mode(mode)[0])
        except (ContbandError, np.linalg.LinAlgError):
            prev = None
            continue
        if prev is not None and (prev[1] - omega) * (w - omega) <= 0.0 and w != prev[1]:
            t = (omega - prev[1]) / (w - prev[1])
            return prev[0] + t * (p - prev[0]), (prev[0] if t < 0.5 else float(p))
        prev = (float(p), w)
    return None
