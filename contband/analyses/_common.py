"""Helpers shared by the analysis entry points, and each analysis' documented defaults."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from contband._core import checks
from contband._core.checks import integer, number
from contband._core.errors import ContbandWarning, ParameterError
from contband._core.resources import available_memory, format_bytes, require_memory
from contband.analyses.harmonic_control import MAX_HARMONICS, check_tolerance
from contband.analyses.tracer import DEFAULT_TOL, HarmonicControl
from contband.continuation.options import MAX_POINTS, NewtonOptions, StepOptions


@dataclass(frozen=True)
class AnalysisDefaults:
    """The settings an analysis uses for every argument you leave out.

    Attributes
    ----------
    harmonics
        ``"auto"`` (adaptive, accuracy ``tol``; every analysis) or a fixed count.
    tol
        Accuracy tolerance of ``harmonics="auto"``: relative error of frequency,
        amplitude and Fourier coefficients (docs/theory.md §5).
    h_range
        ``(h_min, h_max)`` of the adaptive count; it starts at ``h_min``.
    step
        Arclength step control (complete; a partial :class:`StepOptions` you pass is
        merged into it).
    newton
        Corrector settings.
    """

    harmonics: int | str | None
    tol: float
    h_range: tuple[int, int]
    step: StepOptions
    newton: NewtonOptions = NewtonOptions()


#: Defaults of each analysis (``contband.defaults(name)``); the step is in the units of
#: each problem's arclength norm (``ln a`` for backbones, the weighted frequency for
#: responses).
DEFAULTS: dict[str, AnalysisDefaults] = {
    "backbone": AnalysisDefaults(
        "auto", DEFAULT_TOL, (4, 32),
        StepOptions(ds=0.1, ds_min=1e-7, ds_max=0.3, max_points=400).merged()),
    "response": AnalysisDefaults(
        "auto", DEFAULT_TOL, (4, 32),
        StepOptions(ds=0.02, ds_min=1e-7, ds_max=0.1, max_points=1000).merged()),
    "parameter": AnalysisDefaults(
        "auto", DEFAULT_TOL, (4, 32),
        StepOptions(ds=0.02, ds_min=1e-7, ds_max=0.1, max_points=400).merged()),
    "fold": AnalysisDefaults(
        "auto", DEFAULT_TOL, (4, 32),
        StepOptions(ds=0.02, ds_min=1e-7, ds_max=0.1, max_points=400).merged()),
}


def defaults(analysis: str) -> AnalysisDefaults:
    """The documented defaults of ``analysis``: backbone, response, parameter or fold."""
    if not isinstance(analysis, str) or analysis not in DEFAULTS:
        raise ParameterError(f"unknown analysis {checks.show(analysis)}; valid: "
                             f"{', '.join(DEFAULTS)}")
    return DEFAULTS[analysis]


#: The adaptive count's range when ``h_range`` is not given ([KL09]: 4 to 32).
DEFAULT_H_RANGE = (4, 32)


def refuse_unused_harmonic_options(harmonics, h_range=None, h_max=None) -> None:
    """Refuse ``h_range`` and ``h_max`` where ``harmonics`` leaves them without effect.

    ``h_range`` is the range of ``harmonics="auto"``: a fixed count has none, and a
    :class:`~contband.analyses.harmonic_control.HarmonicControl` holds its own.
    ``h_max`` (the harmonic budget) ends an adaptive branch: a fixed count never reaches
    it. The settings of a HarmonicControl that it never uses
    (:meth:`~contband.analyses.harmonic_control.HarmonicControl.unused_settings`) are
    refused too. Called by the public analyses (as the command line refuses ``--h-range`` and
    ``--h-max`` with a fixed ``--harmonics``), not by the internal starts that pass the
    checked range on.
    """
    auto = isinstance(harmonics, str) and harmonics == "auto"
    control = harmonics if isinstance(harmonics, HarmonicControl) else None
    if h_range is not None and not auto:
        if control is not None:
            raise ParameterError("h_range cannot be used with a HarmonicControl as harmonics "
                                 "(it would have no effect): give h_min and h_max there")
        raise ParameterError(f"h_range applies to harmonics='auto' only; with harmonics="
                             f"{checks.show(harmonics)} the count is fixed (it would have "
                             "no effect)")
    if control is not None and control.unused_settings():
        raise ParameterError(control.unused_settings()[0] + " (it would have no effect)")
    if h_max is not None and not auto and (control is None or not control.adaptive):
        raise ParameterError(f"h_max (the harmonic budget) applies to an adaptive count "
                             f"only (harmonics='auto'); with harmonics="
                             f"{checks.show(harmonics, 40)} the count is fixed (it would "
                             "have no effect)")


def refuse_unused_continuer_options(continuer, step=None, newton=None,
                                    max_points=None) -> None:
    """Refuse ``step``, ``newton`` and ``max_points`` beside a Continuer instance.

    An instance keeps its own step control and corrector settings
    (:func:`~contband.analyses.tracer.make_continuer`): the analysis' would have no
    effect, so they are set on the instance instead.
    """
    from contband.continuation._base import Continuer

    if isinstance(continuer, Continuer):
        given = [k for k, v in (("step", step), ("newton", newton),
                                ("max_points", max_points)) if v is not None]
        if given:
            raise ParameterError(f"{', '.join(given)} cannot be used with a Continuer "
                                 f"instance as continuer (it keeps its own step and newton "
                                 f"options: set them there, e.g. "
                                 f"{type(continuer).__name__}(step=StepOptions(max_points=N)))")


def harmonic_control(harmonics, eps2: float | None, h_range: tuple[int, int] | None,
                     tol: float | None = None) -> HarmonicControl:
    """The harmonic control of an analysis.

    ``harmonics`` is ``"auto"`` (adaptive in ``h_range``), an integer count, or a
    :class:`~contband.analyses.harmonic_control.HarmonicControl` with every setting.

    ``tol`` is the accuracy contract (default
    :data:`~contband.analyses.harmonic_control.DEFAULT_TOL` for ``"auto"``); ``eps2``
    selects [KL09]'s criterion instead. With a fixed count, a given ``tol`` (or ``eps2``)
    checks and flags every point; without, the error estimate is only reported at some
    points.
    """
    if isinstance(harmonics, HarmonicControl):  # every setting given explicitly
        if tol is not None or eps2 is not None:
            raise ParameterError("with a HarmonicControl as harmonics, give its tol there")
        return harmonics
    if tol is not None and eps2 is not None:
        raise ParameterError("give tol (the accuracy contract) or eps2 ([KL09]'s criterion), "
                             "not both")
    if h_range is None:
        h_range = DEFAULT_H_RANGE
    try:
        h_min, h_max = (int(v) for v in h_range)
    except (TypeError, ValueError):
        raise ParameterError(f"h_range must be a pair (h_min, h_max) of integers, got "
                             f"{h_range!r}") from None
    if harmonics == "auto":
        if not 1 <= h_min <= h_max:
            raise ParameterError(f"h_range must satisfy 1 <= h_min <= h_max, got {h_min}:{h_max}")
        if eps2 is not None:
            return HarmonicControl.kl09(eps2, h_min, h_max)
        return HarmonicControl(h_start=h_min, h_min=h_min, h_max=h_max,
                               tol=DEFAULT_TOL if tol is None else tol)
    try:
        n = int(harmonics)
        if n != harmonics:
            raise ValueError
    except (TypeError, ValueError):
        raise ParameterError(f"harmonics must be 'auto' or an integer >= 1 and <= "
                             f"{MAX_HARMONICS}, got {harmonics!r}") from None
    if eps2 is not None:
        return HarmonicControl.fixed(n, eps2, criterion="eps2")
    return HarmonicControl.fixed(n, tol)


def check_harmonics(harmonics, eps2, h_range) -> None:
    """Validate ``harmonics`` (``"auto"`` or an integer >= 1), ``eps2`` and ``h_range``.

    Called by the entry points before :func:`harmonic_control`, so that ``4.5`` or
    ``True`` are refused instead of being taken as ``4`` or ``1``. A
    :class:`~contband.analyses.harmonic_control.HarmonicControl` carries its own validated settings.
    """
    if isinstance(harmonics, HarmonicControl):
        return
    if h_range is None:
        h_range = DEFAULT_H_RANGE
    if not (isinstance(harmonics, str) and harmonics == "auto"):
        if isinstance(harmonics, str):
            raise ParameterError(f"harmonics must be 'auto' or an integer >= 1 and <= "
                                 f"{MAX_HARMONICS}, got {harmonics!r}")
        integer("harmonics", harmonics, 1, MAX_HARMONICS)
    if eps2 is not None:
        number("eps2", eps2, positive=True)
    if isinstance(h_range, (str, bytes)) or not hasattr(h_range, "__len__") \
            or len(h_range) != 2:
        raise ParameterError(f"h_range must be a pair (h_min, h_max) of integers, got "
                             f"{h_range!r}")
    lo, hi = (integer(f"h_range[{i}]", v, 1, MAX_HARMONICS) for i, v in enumerate(h_range))
    if lo > hi:
        raise ParameterError(f"h_range must satisfy 1 <= h_min <= h_max, got {lo}:{hi}")


def controlled(harmonics, eps2, h_range, tol, h_max=None,
               max_seconds=None) -> tuple[HarmonicControl, float | None]:
    """The checked harmonic control and time budget of an analysis.

    ``h_max`` (the harmonic budget) replaces the upper end of ``h_range`` (and the
    ``h_max`` of a :class:`~contband.analyses.harmonic_control.HarmonicControl`); a fixed count
    above it is refused. ``max_seconds`` is checked (> 0) and returned.
    """
    from contband.analyses.limits import check_budgets

    if h_range is None:
        h_range = DEFAULT_H_RANGE
    max_seconds, h_range = check_budgets(max_seconds, h_max, h_range)
    check_harmonics(harmonics, eps2, h_range)
    control = harmonic_control(harmonics, eps2, h_range, tol)
    if h_max is not None:
        if control.adaptive:
            if h_max < control.h_start:
                raise ParameterError(f"h_max must be >= the starting harmonic count "
                                     f"{control.h_start}, got {h_max}")
            control = dataclasses.replace(control, h_max=int(h_max))
        elif control.h_max > h_max:
            raise ParameterError(f"harmonics = {control.h_max} exceeds h_max = {h_max}")
    return control, max_seconds
#: The methods of a ``sink`` (the archive writer's protocol).
SINK_METHODS = ("on_start", "on_point", "on_end")


def _system(name, value):
    from contband.systems._base import System

    return checks.instance(name, value, System, "a contband System (e.g. contband.Duffing())")


def _continuer(name, value):
    from contband.analyses.tracer import CONTINUERS
    from contband.continuation._base import Continuer

    if isinstance(value, Continuer):
        return value
    if not isinstance(value, str) or value not in CONTINUERS:
        raise ParameterError(f"{name} must be one of {', '.join(map(repr, CONTINUERS))} or a "
                             f"Continuer instance, got {checks.show(value)}")
    return value


def _harmonics(name, value):
    if isinstance(value, HarmonicControl) or (isinstance(value, str) and value == "auto"):
        return value
    if isinstance(value, str):
        raise ParameterError(f"{name} must be 'auto', an integer >= 1 and <= {MAX_HARMONICS} "
                             f"or a HarmonicControl, got {checks.show(value)}")
    return integer(name, value, 1, MAX_HARMONICS)


def _h_range(name, value):
    if value is None:  # the default range, DEFAULT_H_RANGE
        return None
    lo, hi = checks.pair(name, value, lambda n, v: integer(n, v, 1, MAX_HARMONICS))
    if lo > hi:
        raise ParameterError(f"{name} must satisfy 1 <= h_min <= h_max, got {lo}:{hi}")
    return lo, hi


def _sink(name, value):
    return checks.protocol(name, value, SINK_METHODS, "an archive writer (a sink)")


#: How each common argument of the analyses is checked (:func:`check_arguments`).
CHECKS = {
    "system": _system,
    "harmonics": _harmonics,
    "tol": lambda n, v: checks.optional(check_tolerance, n, v),
    "eps2": lambda n, v: checks.optional(check_tolerance, n, v),
    "h_range": _h_range,
    "mode": lambda n, v: checks.optional(integer, n, v, 1),
    "ref_dof": lambda n, v: checks.optional(integer, n, v, 0),
    "continuer": _continuer,
    "step": lambda n, v: checks.optional(checks.instance, n, v, StepOptions),
    "newton": lambda n, v: checks.optional(checks.instance, n, v, NewtonOptions),
    "max_points": lambda n, v: checks.optional(integer, n, v, 1, MAX_POINTS),
    "progress": checks.function,
    "name": checks.text,
    "stability": checks.flag,
    "sink": _sink,
    "report_at": checks.numbers_list,
    "report_at_frequency": lambda n, v: checks.numbers_list(n, v, positive=True),
    "report_amplitude": lambda n, v: checks.numbers_list(n, v, nonnegative=True),
}


def check_arguments(**arguments) -> dict:
    """Check the common arguments of an analysis by name (:data:`CHECKS`); return them.

    Called first thing by every analysis, so that a wrong type or value is refused at
    once with the argument's name, before anything is built or computed.
    """
    out = {}
    for name, value in arguments.items():
        out[name] = CHECKS[name](name, value)
    return out


def check_memory(system, control: HarmonicControl) -> None:
    """Refuse an analysis that cannot fit in memory at its first harmonic count.

    The count measured is the error estimate's, :math:`H' = H + \\max(2, \\lfloor H/4
    \\rfloor)`: every analysis estimates its error (a fixed count at some points), and that
    factorization is the largest.

    A :class:`~contband._core.errors.ResourceError` names the estimate
    (:meth:`~contband.systems._base.System.analysis_memory`) and the memory available.
    If only the largest adaptive count would not fit, a warning says so (the count is
    raised only where ε2 asks for it).
    """
    # the peak is the error estimate's solve, with H' = beyond(H) harmonics
    need, detail = system.analysis_memory(HarmonicControl.beyond(control.h_start))
    require_memory(need, f"an analysis of model '{system.name}' ({detail}: the error "
                         f"estimate of {control.h_start})")
    if control.h_max > control.h_start:
        need_max, _ = system.analysis_memory(HarmonicControl.beyond(control.h_max))
        if need_max > available_memory():
            import warnings

            warnings.warn(f"with up to {control.h_max} harmonics this analysis may need "
                          f"{format_bytes(need_max)}, more than the "
                          f"{format_bytes(available_memory())} available; lower h_max",
                          ContbandWarning, stacklevel=3)


def check_range(name: str, rng, positive: bool = False) -> tuple[float, float]:
    """Validate a ``(start, end)`` pair of finite numbers (booleans are refused)."""
    try:
        if isinstance(rng, (str, bytes, dict, set)) or len(rng) != 2:
            raise TypeError
        a, b = (number(name, v) for v in rng)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair START:END of numbers, got "
                             f"{checks.show(rng)}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        raise ParameterError(f"{name} must be two different finite numbers, got {a}:{b}")
    if positive and (a < 0 or b <= 0):
        raise ParameterError(f"{name} must satisfy 0 <= START and 0 < END, got {a}:{b}")
    return a, b


def resolve_step(step: StepOptions | None, max_points, analysis: str) -> StepOptions:
    """The analysis' default step control with ``step``'s given fields and ``max_points``."""
    if step is not None and not isinstance(step, StepOptions):
        raise ParameterError(f"step must be a StepOptions, got {type(step).__name__}")
    step = (step or StepOptions()).merged(DEFAULTS[analysis].step)
    if max_points is not None:
        step = dataclasses.replace(step, max_points=integer("max_points", max_points, 1,
                                                                MAX_POINTS))
    return step


def control_settings(control: HarmonicControl) -> dict:
    """The harmonic control as branch settings."""
    return {"h_start": control.h_start, "h_min": control.h_min, "h_max": control.h_max,
            "tol": control.tol, "criterion": control.criterion,
            "adaptive": control.adaptive}
