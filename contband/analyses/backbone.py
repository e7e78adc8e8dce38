"""Backbone curves: free periodic vibration continued in amplitude from a linear mode."""

from __future__ import annotations

from contband._core import checks, threads
from contband._core.checks import integer, numbers_list
from contband._core.errors import ParameterError
from contband.analyses._common import (
    check_arguments,
    check_range,
    controlled,
    refuse_unused_continuer_options,
    refuse_unused_harmonic_options,
)
from contband.analyses.branches import linear_backbone
from contband.analyses.finite_amplitude import finite_amplitude_backbone
from contband.analyses.limits import Limits
from contband.analyses.starts import linear_start as linear_start  # the old path
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.systems._base import System


@threads.managed
def backbone(
    system: System,
    amplitude: tuple[float, float],
    *,
    harmonics="auto",
    tol: float | None = None,
    eps2: float | None = None,
    h_range: tuple[int, int] | None = None,
    mode: int = 1,
    ref_dof: int | None = None,
    continuer="palc",
    step: StepOptions | None = None,
    newton: NewtonOptions | None = None,
    max_points: int | None = None,
    progress=None,
    name: str = "backbone",
    report_at=(),
    report_at_frequency=(),
    stability: bool = False,
    sink=None,
    start: str = "linear",
    h_max: int | None = None,
    max_seconds: float | None = None,
    resonance: str = "end",
) -> Branch:
    """Trace the backbone (free-vibration frequency vs amplitude) of a linear mode.

    Parameters
    ----------
    system
        Any :class:`System` (forcing is ignored: free vibration).
    amplitude
        ``(A0, A1)`` in the system's non-dimensional amplitude (``A / amplitude_scale``,
        i.e. ``A/L`` for strings), :math:`A = \\max_t |q_r(t)|` at the reference DOF ``r``
        (mid-span transverse DOF for strings). With ``A0 = 0`` the exact linear limit
        is the first point and continuation starts at ``1e-3 * A1``.
    harmonics
        ``"auto"`` (adaptive within ``h_range``, keeping the estimated relative error of
        frequency, amplitude and Fourier coefficients below ``tol``), a fixed integer, or
        a :class:`~contband.analyses.harmonic_control.HarmonicControl` with every setting.
    tol
        Accuracy tolerance, 1e-13 to 0.5 (default 1e-4; docs/theory.md §5). With a fixed
        count, a given ``tol`` checks and flags every point (``tolerance_met``,
        ``accuracy_flag``).
    eps2
        Use [KL09]'s criterion instead: keep :math:`\\varepsilon_2` below ``eps2`` (the
        paper uses 0.1, which allows errors of several percent and misses the internal
        resonances of the string).
    mode
        Linear mode (1-based, ascending frequency) the backbone emanates from.
    continuer, step, newton, max_points
        Continuation settings; ``ds`` is in units of :math:`\\ln a`; ``max_points``, when
        given, overrides ``step.max_points``. A :class:`~contband.continuation._base.Continuer`
        instance keeps its own step and corrector settings: ``step``, ``newton`` and
        ``max_points`` beside it are refused (they would have no effect); so are ``h_range``
        and ``h_max`` with a fixed ``harmonics``.
    report_at
        Amplitudes (same units as ``amplitude``) at which points are located exactly and
        labelled ``"UZ"`` (e.g. to compare formulations or read off values).
    report_at_frequency
        Non-dimensional frequencies ``F`` (``|omega| / frequency_scale``) at which points
        are located exactly and labelled ``"UZ"`` (level sets of a surface, [KL09] Fig. 7).

    stability
        Compute Floquet multipliers by Hill's method at every point (``stable``,
        ``n_unstable``, ``max_multiplier``) and detect period doubling (PD) and
        Neimark-Sacker (NS) bifurcations (:mod:`contband.analyses.stability`).
    start
        ``"linear"`` (the linear mode ``mode``; refused, with the reason, where it has no
        real frequency, e.g. the band in air above V = 1.06 on the default mesh), or, above
        the critical speed, a finite-amplitude start in the middle of ``amplitude``:
        ``"rotating_wave"`` or ``"air_density"``
        (:func:`~contband.analyses.supercritical.supercritical_backbone`: ``"auto"``
        starts with 8 harmonics and adapts them to ``tol``; the branch is traced both
        ways from the start and ends where it ends).

    sink
        Observer of the tracer (e.g. an archive writer streaming every point); see
        :func:`~contband.analyses.tracer.trace`.
    h_max
        Harmonic budget (default: the end of ``h_range``): where the error estimate
        exceeds ``tol`` with ``h_max`` harmonics the branch ends with
        ``Status.MAX_HARMONICS`` and the reason (which harmonic and mode need more).
    max_seconds
        Time budget: the branch ends with ``Status.MAX_SECONDS`` after this long.
    resonance
        ``"end"`` (default): at a fold in amplitude caused by an internal resonance
        (harmonic ``k`` of the backbone driving another linear mode ``m``; the branch
        turns back onto that mode) the branch ends with ``Status.INTERNAL_RESONANCE``;
        ``settings["reason"]`` names ``k`` and ``m`` and ``settings["resonance"]`` holds
        the diagnosis. ``"follow"``: follow the branch through the fold with the
        harmonics it needs (until the range, a budget, or a stall ends it).

    Returns
    -------
    Branch
        Points carry ``frequency``, ``F``, ``amplitude``, ``amplitude_span``,
        ``harmonics``, ``epsilon2``, ``error_estimate`` (and its parts
        ``error_frequency``, ``error_amplitude``, ``error_coefficients``),
        ``tolerance_met``, ``accuracy_flag``, ``xi`` and ``damping_ratio`` in
        ``point.data``; folds (LP) and branch points (BP) are labelled;
        ``branch.settings["accuracy"]`` summarises the accuracy.
    """
    check_arguments(system=system, harmonics=harmonics, tol=tol, eps2=eps2, h_range=h_range,
                    mode=mode, ref_dof=ref_dof, continuer=continuer, step=step, newton=newton,
                    max_points=max_points, progress=progress, name=name,
                    report_at_frequency=report_at_frequency, stability=stability, sink=sink)
    refuse_unused_harmonic_options(harmonics, h_range, h_max)
    refuse_unused_continuer_options(continuer, step, newton, max_points)
    start = _check_start(start, ref_dof=ref_dof, step=step, newton=newton, sink=sink,
                         continuer=continuer, stability=stability,
                         report_at_frequency=list(report_at_frequency))
    a0, a1 = check_range("amplitude", amplitude)
    if a1 <= a0:
        raise ParameterError(f"amplitude must increase: START < END, got {a0:g}:{a1:g}")
    if a0 < 0:
        raise ParameterError(f"amplitude must satisfy 0 <= START < END, got {a0:g}:{a1:g}")
    mode = integer("mode", mode, 1)
    report_at = numbers_list("report_at", report_at, positive=True)
    control, max_seconds = controlled(harmonics, eps2, h_range, tol, h_max, max_seconds)
    limits = Limits(max_seconds=max_seconds, resonance=resonance, mode=mode)
    if start != "linear":
        return _finite_amplitude_start(system, (a0, a1), start, harmonics, eps2, h_range,
                                       mode, max_points, progress, name, report_at, tol,
                                       limits, control)
    ref = None if ref_dof is None else integer("ref_dof", ref_dof, 0, system.n_dof - 1)
    return linear_backbone(system, a0, a1, control=control, limits=limits, mode=mode,
                           ref_dof=ref, continuer=continuer, step=step, max_points=max_points,
                           newton=newton, progress=progress, name=name, report_at=report_at,
                           report_at_frequency=report_at_frequency, stability=stability,
                           sink=sink)


#: What ``backbone(start=...)`` above the critical speed cannot use, with the "unused" value.
_NOT_WITH_START = {"ref_dof": None, "step": None, "newton": None, "sink": None,
                   "continuer": "palc", "stability": False, "report_at_frequency": []}


def _check_start(start, **given) -> str:
    """``start``, checked; refuse the arguments a supercritical start cannot use."""
    start = checks.text("start", start, choices=("linear", "rotating_wave", "air_density"))
    if start != "linear":  # no events, no sink, its own continuer
        unused = [k for k, v in given.items() if v != _NOT_WITH_START[k]]
        if unused:
            raise ParameterError(f"{', '.join(unused)} cannot be used with start={start!r} "
                                 "(supercritical_backbone traces its branch without "
                                 "them; the harmonics and tol apply as below V = 1)")
    return start


def _finite_amplitude_start(system, amplitude, start, harmonics, eps2, h_range, mode,
                            max_points, progress, name, report_at, tol, limits,
                            control) -> Branch:
    """``backbone(start="rotating_wave" | "air_density")``: see ``supercritical_backbone``."""
    if start not in ("rotating_wave", "air_density"):
        raise ParameterError(
            f"start must be 'linear', 'rotating_wave' or 'air_density', got {start!r}")
    if "velocity" not in system.p or system.p["velocity"] <= 1.0:
        raise ParameterError(f"start={start!r} is for speeds above the critical one (V > 1)")
    amplitude = check_range("amplitude", amplitude, positive=True)
    h = "auto" if control.adaptive else control.h_start
    branch, info = finite_amplitude_backbone(system, amplitude, start=start,
                                             start_amplitude=None, harmonics=h,
                                             eps2=eps2, h_range=(control.h_min, control.h_max),
                                             mode=mode, max_points=max_points,
                                             progress=progress, report_at=report_at, tol=tol,
                                             limits=limits)
    branch.name = name
    branch.settings["start_info"] = {k: v for k, v in info.get("rotating_wave", {}).items()}
    return branch

