"""Pieces shared by the command modules: models, option parsing, tables, progress lines."""

from __future__ import annotations

import argparse
import logging

import numpy as np

from contband._core.errors import ParameterError
from contband.systems._base import System
from contband.systems.coupled_duffing import CoupledDuffing
from contband.systems.duffing import Duffing
from contband.systems.fluid.band import BandInAir
from contband.systems.string.vacuum import VacuumString

#: Models by CLI name, with the default amplitude and frequency ranges of each.
MODELS: dict[str, tuple[type[System], dict[str, str]]] = {
    "duffing": (Duffing, {"amplitude": "0.01:2", "frequency": "0.5:2.5"}),
    "string": (VacuumString, {"amplitude": "0:0.01", "frequency": "0.6:1.0"}),
    "band": (BandInAir, {"amplitude": "0:0.01", "frequency": "0.2:0.3"}),
    "coupled_duffing": (CoupledDuffing, {"amplitude": "0.01:2", "frequency": "0.8:2.0"}),
}

log = logging.getLogger("contband")


def parse_range(text: str, name: str) -> tuple[float, float]:
    """``"A:B"`` -> ``(A, B)`` with a one-line error naming ``--name``."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ParameterError(f"--{name} must be START:END, got {text!r}")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--{name} must be two numbers START:END, got {text!r}") from None


def parse_settings(pairs: list[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``."""
    out = {}
    for item in pairs:
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def build_model(name: str, pairs: list[str]) -> System:
    """The model called ``name`` with ``--set`` values applied (validated)."""
    if name not in MODELS:
        raise ParameterError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
    cls = MODELS[name][0]
    values = parse_settings(pairs)
    known = {p.name: p for p in cls.parameters}
    unknown = sorted(set(values) - set(known))
    if unknown:
        ranges = "; ".join(p.describe_range() for p in cls.parameters)
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)} for model '{name}'. "
                             f"Valid: {ranges}")
    return cls(**values)


def parse_harmonics(text: str):
    """``"auto"`` or an integer number of harmonics in 1..64."""
    if text == "auto":
        return "auto"
    try:
        n = int(text)
    except ValueError:
        raise ParameterError(f"--harmonics must be 'auto' or an integer in 1..64, got {text!r}") \
            from None
    if not 1 <= n <= 64:
        raise ParameterError(f"--harmonics must be 'auto' or an integer in 1..64, got {n}")
    return n


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """The positional ``model`` and ``--set NAME=VALUE``."""
    p.add_argument("model", nargs="?", default="string",
                   help=f"model: {', '.join(MODELS)} (default: string)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a model parameter (repeatable)")


def summary(branch, elapsed: float) -> str:
    """The table printed after a run: every tenth point, the last and the special ones."""
    cols = ["F", "amplitude", "harmonics", "epsilon2"]
    lines = [f"branch '{branch.name}': {len(branch)} points in {elapsed:.2f} s — "
             f"{branch.message}",
             f"{'#':>5} {'label':5} {'F':>11} {'amplitude':>11} {'H':>3} {'eps2':>9}"]
    pts = branch.points
    idx = sorted(set(list(range(0, len(pts), max(1, len(pts) // 10))) + [len(pts) - 1]
                     + [i for i, _ in branch.special()])) if pts else []
    for i in idx:
        d = pts[i].data
        lines.append(f"{i:5d} {pts[i].label:5} {d.get(cols[0], np.nan):11.6f} "
                     f"{d.get(cols[1], np.nan):11.6g} {int(d.get(cols[2], 0)):3d} "
                     f"{d.get(cols[3], np.nan):9.2e}")
    sp = branch.special()
    if sp:
        lines.append("special points: " + ", ".join(
            f"{p.label}@{i} (F={p.data.get('F', np.nan):.6g}, "
            f"A={p.data.get('amplitude', np.nan):.6g})"
            for i, p in sp))
    return "\n".join(lines)


def progress_line(i, point) -> None:
    """One progress line per point on stderr (through logging)."""
    d = point.data
    log.info("%5d %-2s F=%.6g A=%.5g H=%d eps2=%.1e newton=%d", i, point.label,
             d.get("F", np.nan), d.get("amplitude", np.nan), d.get("harmonics", 0),
             d.get("epsilon2", np.nan), point.iterations)
