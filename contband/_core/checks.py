"""Validation of arguments, with one-line :class:`ParameterError` messages.

The analyses and models check their arguments with these before computing, so that a
bad value fails at once with a message naming the argument and the allowed range
(``mode must be an integer >= 1, got 0``), never as an ``IndexError`` or an
``AttributeError`` later, and ``True`` or ``4.5`` are not silently taken as ``1`` or
``4``. Every message shows the value on one line, shortened (:func:`show`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from contband._core.errors import ParameterError


def _num(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range_text(lo, hi) -> str:
    if lo is not None and hi is not None:
        return f">= {_num(lo)} and <= {_num(hi)}"
    if lo is not None:
        return f">= {_num(lo)}"
    if hi is not None:
        return f"<= {_num(hi)}"
    return ""


def show(value, width: int = 60) -> str:
    """``repr(value)`` on one line, at most ``width`` characters (for error messages)."""
    if isinstance(value, np.ndarray):
        text = f"array of shape {value.shape}"
    else:
        try:
            text = " ".join(repr(value).split())
        except Exception:  # noqa: BLE001 - a repr that fails still names the type
            text = f"<{type(value).__name__}>"
    return text if len(text) <= width else text[: width - 3] + "..."


def _real(value, what: str) -> float:
    """``value`` (a real number; not a bool, not text) as a float, else ``what``'s error."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{what}, got {show(value)}")
    try:
        return float(value)
    except (ValueError, OverflowError):
        raise ParameterError(f"{what}, got {show(value)}") from None


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an ``int`` if it is an integer (``4.0`` is, ``4.5`` and ``True`` are not)."""
    what = f"{name} must be an integer {_range_text(lo, hi)}".rstrip()
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        n = int(value)  # exact, also beyond the range of a float
    else:
        v = _real(value, what)
        if not (math.isfinite(v) and v.is_integer()):
            raise ParameterError(f"{what}, got {show(value)}")
        n = int(v)
    if (lo is not None and n < lo) or (hi is not None and n > hi):
        raise ParameterError(f"{what}, got {show(n)}")
    return n


def number(name: str, value, *, positive: bool = False, nonnegative: bool = False,
           lo: float | None = None, hi: float | None = None) -> float:
    """``value`` as a finite ``float``; ``> 0`` with ``positive``, ``>= 0`` with ``nonnegative``.

    ``lo``/``hi`` bound it further (closed interval).
    """
    cond = " > 0" if positive else " >= 0" if nonnegative else ""
    if lo is not None or hi is not None:
        cond += (" and" if cond else "") + " " + _range_text(lo, hi)
    what = f"{name} must be a finite number{cond}"
    v = _real(value, what)
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0) or (
            lo is not None and v < lo) or (hi is not None and v > hi):
        raise ParameterError(f"{what}, got {show(value)}")
    return v


def optional(check, name: str, value, *args, **kw):
    """``None``, or ``check(name, value, ...)``."""
    return None if value is None else check(name, value, *args, **kw)


def tolerance(name: str, value) -> float:
    """A relative tolerance: a finite number with ``0 < value < 1``."""
    v = number(name, value, positive=True)
    if not v < 1:
        raise ParameterError(f"{name} must satisfy 0 < {name} < 1 (a relative error), got "
                             f"{show(value)}")
    return v


#: Most entries of a list argument such as ``report_at`` (each is an event per step).
MAX_LIST = 10_000


def numbers_list(name: str, values, **kw) -> list[float]:
    """A sequence of finite numbers (e.g. ``report_at``), each checked as :func:`number`."""
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise ParameterError(f"{name} must be a flat sequence of numbers, got "
                                 f"{show(values)}")
        values = values.tolist()
    if isinstance(values, (str, bytes, dict, set)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"{name} must be a sequence of numbers (e.g. [0.1, 0.2]), got "
                             f"{show(values)}")
    values = list(values)
    if len(values) > MAX_LIST:
        raise ParameterError(f"{name} must have at most {MAX_LIST} entries, got "
                             f"{len(values)}")
    return [number(f"{name}[{i}]", v, **kw) for i, v in enumerate(values)]


def flag(name: str, value) -> bool:
    """``True`` or ``False`` (a number or text is refused: ``stability="no"`` is not False)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {show(value)}")
    return bool(value)


def text(name: str, value, *, choices=None) -> str:
    """A non-empty string; one of ``choices`` when given."""
    if not isinstance(value, str) or not value.strip():
        what = f"one of {', '.join(map(repr, choices))}" if choices else "a non-empty string"
        raise ParameterError(f"{name} must be {what}, got {show(value)}")
    if choices is not None and value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(map(repr, choices))}, got "
                             f"{show(value)}")
    return value


def instance(name: str, value, cls, what: str | None = None):
    """``value`` if it is a ``cls`` (a type or a tuple of types), else a one-line error."""
    if not isinstance(value, cls):
        if what is None:
            names = [c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,))]
            what = "a " + " or ".join(names)
        raise ParameterError(f"{name} must be {what}, got {type(value).__name__} "
                             f"{show(value, 40)}")
    return value


def function(name: str, value, allow_none: bool = True):
    """A callable (or ``None``), e.g. ``progress``."""
    if value is None and allow_none:
        return None
    if not callable(value):
        raise ParameterError(f"{name} must be a function{' or None' if allow_none else ''}, "
                             f"got {type(value).__name__} {show(value, 40)}")
    return value


def protocol(name: str, value, methods: tuple[str, ...], what: str):
    """``None`` or an object with the callable ``methods`` (e.g. a sink)."""
    if value is None:
        return None
    missing = [m for m in methods if not callable(getattr(value, m, None))]
    if missing:
        raise ParameterError(f"{name} must be {what} with the methods {', '.join(methods)}, "
                             f"got {type(value).__name__} {show(value, 40)}")
    return value


def pair(name: str, value, check=None) -> tuple:
    """A sequence of exactly two entries (each passed through ``check(name[i], v)``)."""
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.ndim == 1 else value
    if isinstance(value, (str, bytes, dict, set, np.ndarray)) or not hasattr(
            value, "__len__") or len(value) != 2:
        raise ParameterError(f"{name} must be a pair (START, END), got {show(value)}")
    a, b = value
    if check is not None:
        a, b = check(f"{name}[0]", a), check(f"{name}[1]", b)
    return a, b
