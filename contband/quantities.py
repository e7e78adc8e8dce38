"""Names, symbols and units of the per-point quantities, for tables and plot axes.

One place decides how a column is shown: the paper's non-dimensional symbols for the
string models ([KL09]: :math:`A/L`, :math:`F = \\omega/\\omega_{l0}`, :math:`V = v/c`),
physical units for the Duffing oscillators (:math:`\\omega` in rad/s, :math:`A` in m),
the parameter's own name and unit otherwise. It reads only the model metadata stored in
``branch.settings["system"]`` (also in a loaded archive), so it works for both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Models whose frequencies and amplitudes are the paper's non-dimensional ones.
STRING_MODELS = ("string", "band")
#: Models in SI units with unit mass and time scales (``F`` is then omega in rad/s).
SI_MODELS = ("duffing", "coupled_duffing")


def _model(meta: Mapping[str, Any] | None) -> str:
    return str((meta or {}).get("model", ""))


def _unit(name: str, meta: Mapping[str, Any] | None) -> str:
    unit = (meta or {}).get("units", {}).get(name, "")
    return "" if unit in ("", "-") else unit


def continued(settings: Mapping[str, Any]) -> str | None:
    """Name of the parameter a branch was continued in (``None`` for backbone/response)."""
    if settings.get("analysis") in ("parameter", "fold"):
        return str(settings.get("parameter"))
    return None


def header(key: str, meta: Mapping[str, Any] | None) -> str:
    """Short column header for the terminal tables (``F``, ``omega[rad/s]``, ``A/L``, ...)."""
    model = _model(meta)
    if key == "F":
        return "omega[rad/s]" if model in SI_MODELS else "F"
    if key == "amplitude":
        return "A/L" if model in STRING_MODELS else "A[m]" if model in SI_MODELS else "A"
    if key == "velocity":
        return "V"
    if key == "epsilon2":
        return "eps2"
    if key == "error_estimate":
        return "error"
    if key == "harmonics":
        return "H"
    unit = _unit(key, meta)
    return f"{key}[{unit}]" if unit else key


def label(key: str, meta: Mapping[str, Any] | None) -> str:
    """Axis label with symbol and unit, e.g. ``"F = ω/ω_l0"`` or ``"ω [rad/s]"``."""
    model = _model(meta)
    if key == "F":
        if model in STRING_MODELS:
            return r"$F = \omega/\omega_{l0}$"
        return r"$\omega$ [rad/s]" if model in SI_MODELS else r"$|\omega|/\omega_{ref}$"
    if key == "frequency":
        return r"$\omega$ [rad/s]" if model in SI_MODELS or model in STRING_MODELS \
            else r"$|\omega|$"
    if key == "amplitude":
        if model in STRING_MODELS:
            return r"$A/L$ (mid-span $\max\,|w|/L$)"
        return r"$A = \max\,|x_1|$ [m]" if model in SI_MODELS else r"$A = \max\,|q_r|$"
    if key == "velocity":
        return r"$V = v/c$"
    unit = _unit(key, meta)
    return f"{key} [{unit}]" if unit else key


def title(analysis: str, meta: Mapping[str, Any] | None, continued_in: str | None = None,
          fixed: str = "") -> str:
    """Plot title: the analysis, the model and, for the string models, the velocity V.

    The velocity is left out when it is the continued parameter (it varies); ``fixed``
    (e.g. ``"A/L = 0.002"``) is appended.
    """
    model = _model(meta) or "model"
    params = (meta or {}).get("parameters", {})
    extra = ""
    if model in STRING_MODELS and "velocity" in params and continued_in != "velocity":
        extra = f", V = {float(params['velocity']):g}"
    return f"{analysis}: {model}{extra}" + (f", {fixed}" if fixed else "")
