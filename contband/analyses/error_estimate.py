"""The error estimate of the accuracy contract: one Newton step with more harmonics.

A point of a branch with :math:`H` harmonics is zero-padded to
:math:`H' = H + \\max(2, \\lfloor H/4\\rfloor)` harmonics and moved by one Newton step
(or converged) on the hyperplane through it normal to the branch; the estimate is the
largest relative change of frequency, amplitude and Fourier coefficients
(:mod:`~contband.analyses.harmonic_control`, docs/theory.md §5). Also the cached
:math:`\\varepsilon_2` of a point.
"""

from __future__ import annotations

import math

import numpy as np

from contband._core.errors import ContbandError, ParameterError
from contband._core.linalg import bordered, factorize
from contband.analyses.amplitude import peak_location
from contband.analyses.harmonic_control import HarmonicControl, odd_only
from contband.continuation._base import Continuer
from contband.continuation.branch import Point


def point_epsilon2(problem, point: Point) -> float:
    """ε2 of ``point`` (cached in ``point.data``: the harmonic control and the record share it)."""
    if "epsilon2" not in point.data or not np.isfinite(point.data["epsilon2"]):
        x, omega, xi = problem.state(point.u, point.lam)
        point.data["epsilon2"] = problem.hb_at(point.lam).epsilon2(x, omega, xi)
    return point.data["epsilon2"]


def relative_changes(problem, z0: np.ndarray, z1: np.ndarray,
                     peak0=None) -> tuple[float, float, float]:
    """Relative changes of frequency, amplitude and coefficients from ``z0`` to ``z1``.

    ``z = [u, lam]`` of ``problem``; ``peak0`` is ``(amplitude, tau*, ...)`` of
    :func:`~contband.analyses.amplitude.peak_location` at ``z0`` if known. The change of
    the amplitude :math:`A = \\max_\\tau|q_r|` is its first-order change by the envelope
    theorem, :math:`\\mathrm{sign}\\,q_r(\\tau^*)\\,[1, \\cos k\\tau^*, \\sin k\\tau^*]\\cdot
    \\Delta X_r` (the changes measured here are of the order of the tolerance: the
    second-order term is below rounding). The coefficients are compared in the arclength
    units (divided by the DOF scales, so that e.g. pressures count like displacements).
    """
    n = problem.size
    x0, w0, _ = problem.state(z0[:n], z0[-1])
    x1, w1, _ = problem.state(z1[:n], z1[-1])
    hb0 = problem.hb_at(z0[-1])
    X0, X1 = hb0.coefficients(x0), hb0.coefficients(x1)
    ref = hb0.system.amplitude_dof()
    a0, tau = (peak_location(X0[:, ref])[:2] if peak0 is None else peak0[:2])
    k = np.arange(1, (X0.shape[0] - 1) // 2 + 1)
    basis = np.empty(X0.shape[0])
    basis[0] = 1.0
    basis[1::2], basis[2::2] = np.cos(k * tau), np.sin(k * tau)
    sign = 1.0 if basis @ X0[:, ref] >= 0 else -1.0
    da = sign * float(basis @ (X1[:, ref] - X0[:, ref]))
    d = 1.0 / np.asarray(hb0.system.dof_scale(), dtype=float)
    size = np.linalg.norm(X0 * d)
    freq = abs(abs(w1) - abs(w0)) / abs(w0) if w0 else 0.0
    amp = abs(da) / a0 if a0 > 0 else 0.0
    coef = float(np.linalg.norm((X1 - X0) * d) / size) if size > 0 else 0.0
    return float(freq), float(amp), coef


def resized_problem(holder: dict, problem, h: int):
    """``problem`` with ``h`` harmonics, cached per run (its discretization is reused)."""
    cache = holder.setdefault("by_harmonics", {})
    key = (id(problem.hb.system), h)
    if key not in cache:
        cache[key] = problem if problem.n_harmonics == h else problem.resized(h)
    return cache[key]


def more_harmonics(holder: dict, problem, point: Point, h_new: int, cont: Continuer | None):
    """The point with ``h_new`` harmonics, on the hyperplane through it normal to the branch.

    With ``cont`` the point is converged (Newton); without, one Newton step is taken
    (the error estimate). Returns ``(new_problem, z0, z)`` with ``z0`` the zero-padded
    point and ``z = [u, lam]`` at ``h_new`` harmonics; ``z`` is None when Newton fails.
    """
    new = resized_problem(holder, problem, h_new)
    u0 = problem.convert(point.u, new)
    t = np.append(problem.convert(point.tangent[:-1], new), point.tangent[-1])
    w = np.asarray(new.scale(u0), dtype=float)
    z0 = np.append(u0, point.lam)
    row = t * w * w
    if cont is not None:
        # start from the error estimate's Newton step when it was taken with h_new
        # harmonics: it lies on the same hyperplane, one iteration closer
        step = point.data.get("_step")
        start = step[1] if step is not None and step[0] == h_new else z0
        try:
            z, _ = cont.correct(new, start, row, w)
        except ParameterError:
            # the normal hyperplane left the parameter's range (a point on its bound, e.g.
            # velocity 0): converge at the point's parameter instead
            z, _ = cont.correct(new, z0, None, w)
        return new, z0, z
    j_u, j_lam = new.jacobian(u0, point.lam)
    r = new.residual(u0, point.lam)
    try:
        lu = factorize(bordered(j_u, np.asarray(j_lam), row), new)
        dz = lu.solve(-np.append(r, 0.0))
    except ContbandError:
        return new, z0, None
    z = z0 + dz
    return new, z0, (z if np.all(np.isfinite(z)) else None)


def estimate_error(holder: dict, problem, point: Point) -> float:
    """The error estimate of ``point`` (cached in ``point.data``; NaN if not available).

    One Newton step with :math:`H'` = :meth:`HarmonicControl.beyond` harmonics normal
    to the branch; ``point.data`` gets ``error_frequency``, ``error_amplitude``,
    ``error_coefficients`` and their maximum ``error_estimate``.
    """
    d = point.data
    if np.isfinite(d.get("error_estimate", np.nan)):
        return d["error_estimate"]
    if not hasattr(problem, "resized") or not np.isfinite(point.lam):
        d["error_estimate"] = math.nan
        return math.nan
    h2 = HarmonicControl.beyond(problem.n_harmonics, odd_only(problem, point))
    new, z0, z = more_harmonics(holder, problem, point, h2, None)
    if z is None:
        parts = (math.inf,) * 3
    else:
        d["_step"] = (h2, z)  # a re-solve with h2 harmonics starts here
        parts = relative_changes(new, z0, z, d.get("_peak"))  # the point's own peak
    d.update(error_frequency=parts[0], error_amplitude=parts[1], error_coefficients=parts[2],
             error_estimate=max(parts))
    return d["error_estimate"]
