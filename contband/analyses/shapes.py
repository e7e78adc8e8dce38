"""Deflection shapes :math:`w(x, t)` of a periodic string/band motion ([KL09] Fig. 9).

A point of a string or band branch stores its Fourier coefficients ``(2H + 1, n_dof)``
(``point.data["_x"]``; archives store them per point, zero-padded to the largest H,
which is exact). :func:`deflection` turns them into the transverse field over one period
on the nodes (the FE field is linear between nodes), with the quantities that show the
travelling character of the modes of a moving band:

* the **spatial phase** of the first harmonic, :math:`\\arg \\hat w_1(x)` with
  :math:`w = \\operatorname{Re}(\\hat w_1 e^{i\\omega t}) + \\ldots`, unwrapped along the span,
  and its **span** (max - min): 0 for a standing wave, growing with the transport speed;
* the **mid-span amplitude** :math:`\\max_t|w(L/2, t)|/L` (the reported amplitude) and the
  **span maximum** :math:`\\max_{x,t}|w|/L`, which differ on travelling shapes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contband._core import checks
from contband._core.errors import ParameterError
from contband.analyses.amplitude import peak_location
from contband.continuation.branch import Branch
from contband.discretizations.harmonic_balance import synthesize
from contband.systems.string.vacuum import VacuumString


@dataclass(frozen=True)
class Deflection:
    """Transverse deflection over one period and its phase and amplitude measures.

    Attributes
    ----------
    x
        Node positions :math:`x/L`, supports included, shape ``(n_x,)``.
    tau
        Phases :math:`\\tau = \\omega t` over one period, shape ``(n_t,)``.
    w
        :math:`w(x, t)/L`, shape ``(n_t, n_x)`` (zero at the supports).
    phase
        Unwrapped phase (rad) of the first harmonic at the interior nodes.
    phase_span
        ``max(phase) - min(phase)`` (rad).
    amplitude_mid
        :math:`\\max_t|w(L/2, t)|/L` (exact, at the mid-span node).
    amplitude_span
        :math:`\\max_{x,t}|w(x, t)|/L` (exact: attained at a node).
    F, velocity
        Non-dimensional frequency and speed of the point (NaN if unknown).
    """

    x: np.ndarray
    tau: np.ndarray
    w: np.ndarray
    phase: np.ndarray
    phase_span: float
    amplitude_mid: float
    amplitude_span: float
    F: float = float("nan")
    velocity: float = float("nan")


def _string_of(system) -> VacuumString:
    string = getattr(system, "string", system)
    if not isinstance(string, VacuumString):
        raise ParameterError(f"deflection shapes need a string or band model, got "
                             f"{type(system).__name__}")
    return string


def deflection(system, coefficients: np.ndarray, *, n_t: int = 64, F: float = float("nan"),
               velocity: float | None = None) -> Deflection:
    """:math:`w(x, t)/L` of the coefficients ``(2H + 1, n_dof)`` of a string or band state.

    ``system`` is the model of the branch (its string part fixes the nodes and DOFs; a
    band's structural DOFs come first). ``n_t`` phases cover one period.
    """
    string = _string_of(system)
    X = np.asarray(coefficients, float)
    if X.ndim != 2 or X.shape[1] < string.n_dof or X.shape[0] % 2 != 1:
        raise ParameterError(f"coefficients must have shape (2H + 1, >= {string.n_dof}), "
                             f"got {X.shape}")
    n_t = checks.integer("n_t", n_t, 2, 100_000)
    X = X[:, : string.n_dof]
    length = float(string.p["length"])
    tau = 2.0 * np.pi * np.arange(int(n_t)) / int(n_t)
    w = string.transverse(synthesize(X, tau)) / length
    wd = string.w_dofs
    c = X[1, wd] - 1j * X[2, wd]  # first harmonic: w = Re(c e^{i tau})
    phase = np.unwrap(np.angle(c)) if np.any(c) else np.zeros(wd.size)
    peaks = peak_location(X[:, wd])[0] / length
    mid = float(peak_location(X[:, string.mid_span_dof])[0]) / length
    v = float(string.p["velocity"]) if velocity is None else float(velocity)
    return Deflection(string.node_x_all / length, tau, w, phase,
                      float(np.ptp(phase)), mid, float(np.max(peaks)), float(F), v)


def deflection_of_point(system, point, *, n_t: int = 64) -> Deflection:
    """:func:`deflection` of a branch point (:class:`~contband.continuation.branch.Point`)."""
    if "_x" not in point.data:
        raise ParameterError("the point carries no coefficients (point.data['_x'])")
    return deflection(system, point.data["_x"], n_t=n_t, F=point.data.get("F", float("nan")),
                      velocity=point.data.get("velocity"))


def string_from_parameters(parameters: dict) -> VacuumString:
    """The string part of an archived model: a ``VacuumString`` with its parameters."""
    names = {p.name for p in VacuumString.parameters}
    return VacuumString(**{k: v for k, v in parameters.items() if k in names})


def deflection_at(branch, index: int, *, n_t: int = 64) -> Deflection:
    """:func:`deflection` of point ``index`` of a :class:`Branch` or an archived ``BranchTable``.

    The string geometry comes from the branch's own model parameters (``settings`` of a
    branch, the ``parameters`` of an archived one).
    """
    if hasattr(branch, "columns"):
        return deflection_of_row(branch, index, n_t=n_t)
    checks.instance("branch", branch, Branch, "a contband Branch or a loaded branch")
    index = checks.integer("index", index)
    if not -len(branch) <= index < len(branch):
        raise ParameterError(f"index must be in 0..{len(branch) - 1}, got {index}")
    params = branch.settings.get("system", {}).get("parameters")
    if params is None:
        raise ParameterError(f"branch {branch.name!r} does not record its model parameters")
    return deflection_of_point(string_from_parameters(params), branch.points[index], n_t=n_t)


def deflection_of_row(table, index: int, *, n_t: int = 64) -> Deflection:
    """:func:`deflection` of row ``index`` of an archived branch (``contband.load``)."""
    if table.coefficients is None:
        raise ParameterError(f"branch {table.name!r} has no coefficients")
    index = checks.integer("index", index)
    if not -len(table) <= index < len(table):
        raise ParameterError(f"index must be in 0..{len(table) - 1}, got {index}")
    params = table.parameters
    string = string_from_parameters(params)
    f = float(table.columns["F"][index]) if "F" in table.columns else float("nan")
    v = (float(table.columns["velocity"][index]) if "velocity" in table.columns
         else float(params.get("velocity", float("nan"))))
    return deflection(string, table.coefficients[index], n_t=n_t, F=f, velocity=v)
