"""Continuation in a named system parameter at fixed frequency or fixed amplitude."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.analyses._common import check_range, harmonic_control, resolve_step
from contband.analyses.backbone import _control_settings, backbone
from contband.analyses.problems import ForcedParameter, FreeParameter
from contband.analyses.response import linear_guess, response_scale
from contband.analyses.tracer import trace
from contband.continuation._base import parameter_bound_event
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System


def parameter_continuation(
    system: System,
    name: str,
    values: tuple[float, float],
    *,
    frequency: float | None = None,
    amplitude: float | None = None,
    harmonics="auto",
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
) -> Branch:
    """Continue periodic solutions in the system parameter ``name`` over ``values``.

    Exactly one of ``frequency`` and ``amplitude`` must be given:

    * ``frequency`` (angular, model units): forced response at fixed excitation
      frequency, e.g. amplitude against velocity at a given drive;
    * ``amplitude`` (non-dimensional, as in :func:`backbone`): free vibration at
      fixed amplitude, e.g. frequency against velocity at A/L = 0.005 ([KL09] Fig. 8).
      A backbone at ``values[0]`` supplies the start point.

    The parameter must be in ``system.continuable``; its derivative is exact. ``sink``
    observes the tracer (see :func:`~contband.analyses.tracer.trace`).
    """
    if (frequency is None) == (amplitude is None):
        raise ParameterError("give exactly one of frequency= and amplitude=")
    system.require_continuable(name)
    p0, p1 = check_range(name, values)
    par = system.parameter(name)
    p0, p1 = par.validate(p0), par.validate(p1)
    control = harmonic_control(harmonics, eps2, h_range)
    sys0 = system.with_params(**{name: p0})
    p_ref = abs(p1 - p0)
    events = [parameter_bound_event(p1),
              parameter_bound_event(p0 - math.copysign(0.5 * p_ref, p1 - p0),
                                    end_status=Status.LEFT_DOMAIN)]
    step = resolve_step(step, max_points,
                        StepOptions(ds=0.02, ds_min=1e-7, ds_max=0.1, max_points=400))
    sign = 1.0 if p1 > p0 else -1.0
    if frequency is not None:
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
        if amplitude <= 0:
            raise ParameterError(f"amplitude must be > 0, got {amplitude}")
        start = backbone(sys0, (0.0, amplitude), harmonics=harmonics, eps2=eps2,
                         h_range=h_range, mode=mode, newton=newton)
        if not start.success:
            raise ParameterError(
                f"the backbone at {name} = {p0} did not reach amplitude {amplitude}: "
                f"{start.message}")
        last = start.points[-1]
        h = int(last.data["harmonics"])
        control = dataclasses.replace(control, h_start=max(h, control.h_min),
                                      h_max=max(control.h_max, h))
        free = sys0.with_params(force=0.0) if "force" in sys0.p else sys0
        hb = HarmonicBalance(free, h)
        problem = FreeParameter(hb, name, float(np.exp(last.lam)), free.amplitude_dof(),
                                float(last.data["frequency"]), p_ref)
        u0 = last.u
        label = branch_name or f"{name}_at_amplitude"
    branch = trace(problem, u0, p0, control=control, continuer=continuer, step=step,
                   newton=newton, events=events, direction=sign, progress=progress,
                   name=label, stability=stability, sink=sink)
    branch.settings.update(analysis="parameter", parameter=name, values=(p0, p1),
                           fixed="frequency" if frequency is not None else "amplitude",
                           fixed_value=frequency if frequency is not None else amplitude,
                           **_control_settings(control))
    return branch
