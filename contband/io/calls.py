"""Stored calls: how a branch or a task is computed again (``contband resume``).

A call is ``{"function": "module:qualname", "kwargs": {...}}``; every value is stored in a
JSON form (:func:`encode_value`) from which :func:`decode_value` rebuilds it exactly:
numbers, strings, tuples, lists, dicts, arrays, models (by their ``__reduce__``), classes,
enums, dataclasses and module-level functions.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

from contband._core.errors import ArchiveError, ArchiveFormatError


def _qualname(obj) -> str:
    mod, qn = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not mod or not qn or "<" in qn:
        raise ArchiveError(f"{obj!r} is not a module-level object")
    return f"{mod}:{qn}"


def _resolve(text: str):
    mod, _, qn = text.partition(":")
    try:
        obj = importlib.import_module(mod)
    except ImportError as exc:
        raise ArchiveError(f"cannot import {text}: {exc}; put its module on PYTHONPATH") \
            from None
    for part in qn.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ArchiveError(f"cannot import {text}: module {mod} has no {qn}") from None
    return obj


def encode_value(v):
    """A JSON form of ``v`` from which :func:`decode_value` rebuilds it exactly."""
    from contband.systems._base import System

    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, float, np.integer, np.floating)):
        return v.item() if isinstance(v, np.generic) else v
    if isinstance(v, tuple):
        return {"__tuple__": [encode_value(x) for x in v]}
    if isinstance(v, list):
        return [encode_value(x) for x in v]
    if isinstance(v, dict):
        return {"__dict__": {str(k): encode_value(x) for k, x in v.items()}}
    if isinstance(v, np.ndarray):
        return {"__array__": encode_value(v.tolist()), "dtype": v.dtype.str}
    if isinstance(v, System):
        fn, args = v.__reduce__()
        return {"__reduce__": _qualname(fn), "args": [encode_value(a) for a in args]}
    if isinstance(v, type):
        return {"__type__": _qualname(v)}
    if isinstance(v, enum.Enum):
        return {"__enum__": _qualname(type(v)), "name": v.name}
    if dataclasses.is_dataclass(v):
        return {"__dataclass__": _qualname(type(v)),
                "fields": {f.name: encode_value(getattr(v, f.name))
                           for f in dataclasses.fields(v) if f.init}}
    if callable(v):
        name = _qualname(v)
        if _resolve(name) is not v:
            raise ArchiveError(f"{v!r} cannot be found again by its name {name}")
        return {"__function__": name}
    raise ArchiveError(f"cannot store a {type(v).__name__} ({v!r:.60}) in an archive")


def decode_value(v):
    """Inverse of :func:`encode_value` (imports the classes it names)."""
    if isinstance(v, list):
        return [decode_value(x) for x in v]
    if not isinstance(v, dict):
        return v
    if "__tuple__" in v:
        return tuple(decode_value(x) for x in v["__tuple__"])
    if "__dict__" in v:
        return {k: decode_value(x) for k, x in v["__dict__"].items()}
    if "__array__" in v:
        return np.array(decode_value(v["__array__"]), dtype=np.dtype(v["dtype"]))
    if "__reduce__" in v:
        return _resolve(v["__reduce__"])(*[decode_value(a) for a in v["args"]])
    if "__type__" in v:
        return _resolve(v["__type__"])
    if "__enum__" in v:
        return _resolve(v["__enum__"])[v["name"]]
    if "__dataclass__" in v:
        return _resolve(v["__dataclass__"])(**{k: decode_value(x)
                                               for k, x in v["fields"].items()})
    if "__function__" in v:
        return _resolve(v["__function__"])
    raise ArchiveFormatError(f"unknown stored value {v!r:.80}")


#: Keyword arguments never stored with a call (presentation and output, not results).
NOT_STORED = ("progress", "sink")


def encode_call(function, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``{"function": "module:qualname", "kwargs": {...}}`` for a resume."""
    kw = {k: v for k, v in kwargs.items() if k not in NOT_STORED}
    return {"function": _qualname(function),
            "kwargs": {k: encode_value(v) for k, v in kw.items()}}


def try_encode_call(function, kwargs) -> tuple[dict | None, str]:
    """:func:`encode_call`, or ``(None, why)`` when the call cannot be stored."""
    try:
        return encode_call(function, kwargs), ""
    except ArchiveError as exc:
        return None, str(exc)


def decode_call(call: dict[str, Any], what: str) -> tuple[Callable, dict[str, Any]]:
    """The function and keyword arguments of a stored call; one line if impossible."""
    try:
        fn = _resolve(call["function"])
        kwargs = {k: decode_value(v) for k, v in call["kwargs"].items()}
    except ArchiveError as exc:
        raise ArchiveError(f"cannot resume {what}: {exc}") from None
    except (KeyError, TypeError) as exc:
        raise ArchiveFormatError(f"cannot resume {what}: its stored call is malformed "
                                 f"({exc})") from None
    return fn, kwargs

