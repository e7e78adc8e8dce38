"""Helpers shared by the analysis entry points."""

from __future__ import annotations

import dataclasses
import math

from contband._core.checks import integer, number
from contband._core.errors import ContbandWarning, ParameterError
from contband._core.resources import available_memory, format_bytes, require_memory
from contband.analyses.tracer import HarmonicControl


def harmonic_control(harmonics, eps2: float | None, h_range: tuple[int, int]) -> HarmonicControl:
    """``harmonics="auto"`` (adaptive in ``h_range``) or an integer count."""
    h_min, h_max = h_range
    if harmonics == "auto":
        return HarmonicControl(h_start=h_min, h_min=h_min, h_max=h_max,
                               eps2=0.1 if eps2 is None else eps2)
    try:
        n = int(harmonics)
    except (TypeError, ValueError):
        raise ParameterError(f"harmonics must be 'auto' or an integer >= 1, got {harmonics!r}") \
            from None
    control = HarmonicControl.fixed(n)
    if eps2 is not None:
        # a fixed count with a tolerance still reports eps2; the tolerance is informative
        control = HarmonicControl(n, n, n, eps2)
    return control


def check_harmonics(harmonics, eps2, h_range) -> None:
    """Validate ``harmonics`` (``"auto"`` or an integer >= 1), ``eps2`` and ``h_range``.

    Called by the entry points before :func:`harmonic_control`, so that ``4.5`` or
    ``True`` are refused instead of being taken as ``4`` or ``1``.
    """
    if not (isinstance(harmonics, str) and harmonics == "auto"):
        if isinstance(harmonics, str):
            raise ParameterError(f"harmonics must be 'auto' or an integer >= 1, got "
                                 f"{harmonics!r}")
        integer("harmonics", harmonics, 1)
    if eps2 is not None:
        number("eps2", eps2, positive=True)
    if isinstance(h_range, (str, bytes)) or not hasattr(h_range, "__len__") \
            or len(h_range) != 2:
        raise ParameterError(f"h_range must be a pair (h_min, h_max) of integers, got "
                             f"{h_range!r}")
    lo, hi = (integer(f"h_range[{i}]", v, 1) for i, v in enumerate(h_range))
    if lo > hi:
        raise ParameterError(f"h_range must satisfy 1 <= h_min <= h_max, got {lo}:{hi}")


def check_memory(system, control: HarmonicControl) -> None:
    """Refuse an analysis that cannot fit in memory at its first harmonic count.

    A :class:`~contband._core.errors.ResourceError` names the estimate
    (:meth:`~contband.systems._base.System.analysis_memory`) and the memory available.
    If only the largest adaptive count would not fit, a warning says so (the count is
    raised only where ε2 asks for it).
    """
    need, detail = system.analysis_memory(control.h_start)
    require_memory(need, f"an analysis of model '{system.name}' ({detail})")
    if control.h_max > control.h_start:
        need_max, _ = system.analysis_memory(control.h_max)
        if need_max > available_memory():
            import warnings

            warnings.warn(f"with up to {control.h_max} harmonics this analysis may need "
                          f"{format_bytes(need_max)}, more than the "
                          f"{format_bytes(available_memory())} available; lower h_max",
                          ContbandWarning, stacklevel=3)


def check_range(name: str, rng, positive: bool = False) -> tuple[float, float]:
    """Validate a ``(start, end)`` pair of finite numbers (booleans are refused)."""
    try:
        if isinstance(rng, (str, bytes)) or len(rng) != 2:
            raise TypeError
        a, b = (number(name, v) for v in rng)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair START:END of numbers, got {rng!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        raise ParameterError(f"{name} must be two different finite numbers, got {a}:{b}")
    if positive and (a < 0 or b <= 0):
        raise ParameterError(f"{name} must satisfy 0 <= START and 0 < END, got {a}:{b}")
    return a, b


def resolve_step(step, max_points, default):
    """``step`` (or ``default``) with ``max_points`` applied when it is given."""
    step = step or default
    if max_points is not None:
        step = dataclasses.replace(step, max_points=integer("max_points", max_points, 1))
    return step
