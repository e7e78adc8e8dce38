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

from contband._core import threads
from contband._core.checks import flag, integer, number, numbers_list, text
from contband._core.errors import ParameterError
from contband.analyses._common import (
    check_arguments,
    check_memory,
    check_range,
    controlled,
    refuse_unused_continuer_options,
    refuse_unused_harmonic_options,
)
from contband.analyses.parameter import trace_in_parameter
from contband.analyses.starts import LINEAR_SCAN as LINEAR_SCAN  # the old path
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.systems._base import System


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
    h_range: tuple[int, int] | None = None,
    mode: int | None = None,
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
    ``mode`` (default 1) is the linear mode whose backbone starts a free vibration
    (``amplitude=``, or ``frequency=`` with ``free=True``); a forced continuation
    (``frequency=`` alone) starts from the forced solution and refuses it. Options that
    would have no effect are refused: ``amplitude_max`` without ``free``, ``h_range``
    and ``h_max`` with a fixed count.
    """
    check_arguments(system=system, harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range,
                    mode=mode, continuer=continuer, step=step, newton=newton,
                    max_points=max_points, progress=progress, stability=stability, sink=sink)
    refuse_unused_harmonic_options(harmonics, h_range, h_max)
    refuse_unused_continuer_options(continuer, step, newton, max_points)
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
    if mode is not None and frequency is not None and not free:
        raise ParameterError("mode applies to a free vibration (amplitude=, or frequency= "
                             "with free=True); a forced continuation at frequency= starts "
                             "from the forced solution (it would have no effect)")
    mode = 1 if mode is None else integer("mode", mode, 1)
    control, max_seconds = controlled(harmonics, eps2, h_range, tol, h_max, max_seconds)
    h_range = (control.h_min, control.h_max)
    report_at = [par.validate(v) for v in numbers_list("report_at", report_at)]
    check_memory(system, control)
    if free and frequency is not None and amplitude_max is None:
        raise ParameterError(
            f"a free-vibration continuation at fixed frequency needs amplitude_max > 0 "
            f"(the top of the amplitude window), got {amplitude_max}")
    backbone_kw = dict(harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range, mode=mode,
                       newton=newton)
    return trace_in_parameter(system, name, p0, p1, control=control, backbone_kw=backbone_kw,
                              frequency=frequency, amplitude=amplitude, free=free,
                              amplitude_max=amplitude_max, report_at=report_at,
                              continuer=continuer, step=step, max_points=max_points,
                              newton=newton, progress=progress, branch_name=branch_name,
                              stability=stability, sink=sink, max_seconds=max_seconds)
