"""Forced responses: periodic solutions under harmonic excitation, continued in frequency."""

from __future__ import annotations

import logging

from contband._core import threads
from contband._core.checks import flag, numbers_list
from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.analyses._common import (
    check_arguments,
    check_memory,
    check_range,
    control_settings,
    controlled,
    refuse_unused_continuer_options,
    refuse_unused_harmonic_options,
    resolve_step,
)
from contband.analyses.events import frequency_range_events, response_amplitude_events
from contband.analyses.homotopy import force_homotopy
from contband.analyses.limits import Limits
from contband.analyses.problems import ForcedResponse
from contband.analyses.starts import linear_guess, response_scale
from contband.analyses.tracer import trace
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System

log = logging.getLogger("contband")


@threads.managed
def forced_response(
    system: System,
    frequency: tuple[float, float],
    *,
    harmonics="auto",
    tol: float | None = None,
    eps2: float | None = None,
    h_range: tuple[int, int] | None = None,
    continuer="palc",
    step: StepOptions | None = None,
    newton: NewtonOptions | None = None,
    max_points: int | None = None,
    progress=None,
    name: str = "response",
    report_at=(),
    report_amplitude=(),
    amplitude_maximum: bool = True,
    stability: bool = False,
    sink=None,
    h_max: int | None = None,
    max_seconds: float | None = None,
) -> Branch:
    """Trace the forced response over the angular-frequency range ``frequency``.

    Parameters
    ----------
    system
        A :class:`System` with a non-empty :meth:`~System.excitation`.
    frequency
        ``(omega0, omega1)``, angular frequency in the model's time unit; the sweep
        starts at ``omega0`` and ends when the branch reaches ``omega1`` (it may turn
        at folds in between).
    harmonics
        ``"auto"`` (default): the count adapted within ``h_range`` to keep the estimated
        relative error of frequency, amplitude and Fourier coefficients below ``tol``; a
        fixed integer; or a :class:`~contband.analyses.harmonic_control.HarmonicControl` with every
        setting.
    tol
        Accuracy tolerance (default 1e-4 with ``"auto"``; docs/theory.md §5). With a fixed
        count, a given ``tol`` checks and flags every point; without, the error estimate
        is recorded at every 10th and every labelled point (and the branch says that it
        has no tolerance).
    eps2
        [KL09]'s criterion instead of ``tol``: keep :math:`\\varepsilon_2` below ``eps2``.
    step
        Step control; the fields you set override the defaults
        (``contband.defaults("response")``: ``ds=0.02, ds_min=1e-7, ds_max=0.1,
        max_points=1000`` in the weighted norm).
    report_at
        Frequencies at which points are located exactly and labelled ``"UZ"`` (every
        crossing, also on overhanging parts of the curve).
    report_amplitude
        Amplitudes (the reported ``amplitude``, e.g. A/L) at which points are located
        exactly and labelled ``"UA"``: every crossing, e.g. to compare models at the same
        amplitude as in [KL09] Figs. 4-5.
    amplitude_maximum
        Locate every maximum of the amplitude along the branch exactly and label it
        ``"AM"`` (the resonance peak; on a curve that bends over it lies just before the
        upper fold).

    stability
        Compute Floquet multipliers by Hill's method at every point (``stable``,
        ``n_unstable``, ``max_multiplier``) and detect period doubling (PD) and
        Neimark-Sacker (NS) bifurcations (:mod:`contband.analyses.stability`).

    sink
        Observer of the tracer (e.g. an archive writer streaming every point); see
        :func:`~contband.analyses.tracer.trace`.
    h_max, max_seconds
        Harmonic and time budgets, as for :func:`~contband.analyses.backbone.backbone`
        (``Status.MAX_HARMONICS``, ``Status.MAX_SECONDS``).

    Returns
    -------
    Branch
        Folds are labelled ``"LP"``, amplitude maxima ``"AM"``; per-point data as for
        :func:`backbone`.
    """
    check_arguments(system=system, harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range,
                    continuer=continuer, step=step, newton=newton, max_points=max_points,
                    progress=progress, name=name, stability=stability, sink=sink)
    refuse_unused_harmonic_options(harmonics, h_range, h_max)
    refuse_unused_continuer_options(continuer, step, newton, max_points)
    amplitude_maximum = flag("amplitude_maximum", amplitude_maximum)
    w0, w1 = check_range("frequency", frequency, positive=True)
    if w0 <= 0:
        raise ParameterError(f"frequency must be > 0, got {w0}:{w1}")
    if not system.excitation():
        raise ParameterError(f"model '{system.name}' has no excitation; set force != 0")
    report_at = numbers_list("report_at", report_at, positive=True)
    report_amplitude = numbers_list("report_amplitude", report_amplitude, nonnegative=True)
    control, max_seconds = controlled(harmonics, eps2, h_range, tol, h_max, max_seconds)
    limits = Limits(max_seconds=max_seconds)
    check_memory(system, control)
    hb = HarmonicBalance(system, control.h_start)
    x_ref = response_scale(hb, min(w0, w1), max(w0, w1))
    problem = ForcedResponse(hb, x_ref, abs(w1 - w0))
    x0 = linear_guess(hb, w0)
    sign = 1.0 if w1 > w0 else -1.0
    step = resolve_step(step, max_points, "response")
    events = frequency_range_events(w0, w1, report_at)
    events += response_amplitude_events(system.n_dof, system.amplitude_dof(),
                                        system.amplitude_scale(), report_amplitude)
    branch = trace(problem, x0, w0, control=control, continuer=continuer, step=step,
                   newton=newton, events=events, direction=sign, progress=progress, name=name,
                   stability=stability, amplitude_maximum=amplitude_maximum, sink=sink,
                   limits=limits)
    force = system.p.get("force")
    if branch.status is Status.START_FAILED and force and "force" in system.continuable:
        # strongly nonlinear start: reach it by continuation in the force amplitude from
        # a nearly linear response at the same frequency (homotopy)
        ramp = force_homotopy(system, w0, control.h_start)
        if ramp.success:
            x0 = HarmonicBalance.pad(ramp.points[-1].u, hb.n_dof, control.h_start)
            branch = trace(problem, x0, w0, control=control, continuer=continuer,
                           step=step, newton=newton, events=events, direction=sign,
                           progress=progress, name=name, stability=stability,
                           amplitude_maximum=amplitude_maximum, sink=sink, limits=limits)
    branch.settings.update(analysis="response", frequency_range=(w0, w1),
                           **control_settings(control))
    return branch
