"""Amplitudes and time histories of any DOF or linear output of a computed branch.

Every analysis stores, per point, the Fourier coefficients ``point.coefficients`` (rows
:math:`a_0, a_1, b_1, \\ldots`, one column per DOF) and the frequency ``omega``. An
*output* is a linear combination :math:`y = c^T q` of the DOFs: a DOF index, a weight
vector ``c`` of length ``n_dof`` (e.g. the elongation :math:`q_2 - q_1` of a spring is
``c = e_2 - e_1``), or a matrix whose rows are several outputs. Its Fourier coefficients
are ``X @ c``, so the amplitude :math:`\\max_t |y(t)|` is exact (:func:`peak`) and the
time history is the Fourier series itself, not an interpolation.

>>> import contband as cb
>>> b = cb.forced_response(cb.Duffing(c=0.1, force=0.1), (0.5, 1.5), harmonics=5)
>>> a = cb.amplitude(b, 0)  # the same as b.column("amplitude") for the Duffing oscillator
>>> t, y = cb.time_history(b.points[-1], 0, n_samples=64)
"""

from __future__ import annotations

import numpy as np

from contband._core import checks
from contband._core.errors import ParameterError
from contband.analyses.tracer import peak
from contband.continuation.branch import Branch, Point
from contband.discretizations.harmonic_balance import synthesize


def _coefficients(point: Point) -> np.ndarray:
    X = point.coefficients
    if X is None:
        raise ParameterError("the point has no Fourier coefficients; it must "
                             "come from a contband analysis of this session or an archive")
    return np.asarray(X, dtype=float)


def _weights(output, n_dof: int) -> np.ndarray:
    """Weights ``(n_dof, m)`` of the outputs."""
    if output is None:
        return np.eye(n_dof)
    if np.isscalar(output) or isinstance(output, (bool, np.bool_)):
        i = checks.integer("output DOF", output, -n_dof, n_dof - 1)
        c = np.zeros((n_dof, 1))
        c[i, 0] = 1.0
        return c
    try:
        c = np.asarray(output, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"output must be a DOF index, a weight vector of length {n_dof} "
                             f"or a matrix of shape (m, {n_dof}), got "
                             f"{checks.show(output)}") from None
    if not np.all(np.isfinite(c)):
        raise ParameterError("output weights must be finite numbers")
    if c.ndim == 1 and c.size == n_dof:
        return c[:, None]
    if c.ndim == 2 and c.shape[1] == n_dof:
        return c.T
    raise ParameterError(f"output must be a DOF index, a weight vector of length {n_dof} or "
                         f"a matrix of shape (m, {n_dof}), got shape {c.shape}")


def output_coefficients(point: Point, output=None) -> np.ndarray:
    """Fourier coefficients ``(2H + 1, m)`` of the outputs at ``point`` (all DOFs: None)."""
    X = _coefficients(point)
    return X @ _weights(output, X.shape[1])


def amplitude(branch: Branch, output=None) -> np.ndarray:
    """:math:`\\max_t |y(t)|` of the output(s) at every point of ``branch``.

    ``branch`` is a :class:`Branch` or a table read from an archive (:func:`contband.load`).

    Returns shape ``(n_points,)`` for a single output (a DOF index or a weight vector),
    else ``(n_points, m)`` (``output=None``: every DOF). Points without coefficients
    (none from the analyses) raise a :class:`~contband.ParameterError`.
    """
    if not isinstance(getattr(branch, "points", None), list):  # a Branch or a BranchTable
        checks.instance("branch", branch, Branch, "a contband Branch or a loaded table")
    rows = []
    for p in branch.points:
        Y = output_coefficients(p, output)
        rows.append([peak(Y[:, j]) for j in range(Y.shape[1])])
    out = np.array(rows, dtype=float)
    single = output is not None and (np.isscalar(output) or np.ndim(output) == 1)
    return out[:, 0] if single and out.size else out


def time_history(point: Point, output=None, n_samples: int = 256, periods: float = 1.0):
    """Times ``t`` and values ``y(t)`` of the output(s) over ``periods`` periods of ``point``.

    ``y`` has shape ``(n_samples,)`` for a single output, else ``(n_samples, m)``;
    ``t = 0`` is the phase origin of the HB solution (:math:`\\tau = \\omega t`).
    """
    checks.instance("point", point, Point, "a contband Point (e.g. branch.points[-1])")
    n_samples = checks.integer("n_samples", n_samples, 2, 10_000_000)
    periods = checks.number("periods", periods, positive=True, hi=1e6)
    omega = abs(float(point.data.get("omega", point.lam)))
    if not omega > 0:
        raise ParameterError("the point has no positive frequency")
    Y = output_coefficients(point, output)
    tau = 2.0 * np.pi * periods * np.arange(n_samples) / n_samples
    y = synthesize(Y, tau)
    single = output is not None and (np.isscalar(output) or np.ndim(output) == 1)
    return tau / omega, (y[:, 0] if single else y)
