"""Validation of scalar arguments, with one-line :class:`ParameterError` messages.

The analyses and models check their arguments with these before computing, so that a
bad value fails at once with a message naming the argument and the allowed range
(``mode must be an integer >= 1, got 0``), never as an ``IndexError`` later, and
``True`` or ``4.5`` are not silently taken as ``1`` or ``4``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from contband._core.errors import ParameterError


def _range_text(lo, hi) -> str:
    if lo is not None and hi is not None:
        return f"in {lo:g}..{hi:g}"
    if lo is not None:
        return f">= {lo:g}"
    if hi is not None:
        return f"<= {hi:g}"
    return ""


def _real(value, what: str) -> float:
    """``value`` (a real number or its text; not a bool) as a float, else ``what``'s error."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, str)):
        raise ParameterError(f"{what}, got {value!r}")
    try:
        return float(value)
    except ValueError:
        raise ParameterError(f"{what}, got {value!r}") from None


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an ``int`` if it is an integer (``4.0`` is, ``4.5`` and ``True`` are not)."""
    what = f"{name} must be an integer {_range_text(lo, hi)}".rstrip()
    v = _real(value, what)
    if not (math.isfinite(v) and v.is_integer()):
        raise ParameterError(f"{what}, got {value!r}")
    n = int(v)
    if (lo is not None and n < lo) or (hi is not None and n > hi):
        raise ParameterError(f"{what}, got {n}")
    return n


def number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite ``float``; ``> 0`` with ``positive``, ``>= 0`` with ``nonnegative``."""
    cond = " > 0" if positive else " >= 0" if nonnegative else ""
    what = f"{name} must be a finite number{cond}"
    v = _real(value, what)
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0):
        raise ParameterError(f"{what}, got {value!r}")
    return v


def numbers_list(name: str, values, **kw) -> list[float]:
    """A sequence of finite numbers (e.g. ``report_at``), each checked as :func:`number`."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"{name} must be a sequence of numbers, got {values!r}")
    return [number(f"{name}[{i}]", v, **kw) for i, v in enumerate(values)]
