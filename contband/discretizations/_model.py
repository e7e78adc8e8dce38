"""Calls of a model's methods that check what comes back (shapes, NaN/inf, exceptions).

A model written by a user can return the wrong shape (a tangent on another sparsity
pattern), NaN or inf (a square root of a negative number), or raise. Inside a Newton
iteration that would surface much later as a "corrector did not converge" or a
broadcasting error deep in numpy. Every call of a model's time-domain method goes
through :func:`call`, which raises a :class:`~contband._core.errors.ModelError` naming
the method, the quantity and the samples at once. A non-finite result from non-finite
input (the corrector diverged) is passed on: that is the continuation's business.
"""

from __future__ import annotations

import math

import numpy as np

from contband._core.errors import ContbandError, ModelError
from contband.discretizations import model_checks


def _where(system, method: str) -> str:
    return f"{type(system).__name__}.{method}"


def call(system, method: str, *args):
    """``getattr(system, method)(*args)``; its exceptions become :class:`ModelError`.

    Floating-point warnings (overflow, invalid) are not printed: the result is checked
    (:func:`checked`), and a NaN or inf it holds is reported as such.
    """
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return getattr(system, method)(*args)
    except ContbandError:
        raise
    except Exception as exc:  # noqa: BLE001 - the model's own failure, named as such
        text = str(exc).strip().splitlines()
        raise ModelError(f"{_where(system, method)} raised {type(exc).__name__}"
                         f"{': ' + text[0][:160] if text else ''}") from exc


def checked(system, method: str, value, shape: tuple[int, ...], q: np.ndarray,
            qd: np.ndarray, what: str = "") -> np.ndarray:
    """``value`` as an array of ``shape``, finite wherever ``q`` and ``qd`` are finite."""
    # the usual case in one cheap pass (a float array of the right shape whose sum is
    # finite has no NaN or inf); the error text is only built for a failure
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape
            and math.isfinite(value.sum())):
        return value
    name = _where(system, method) + (f" ({what})" if what else "")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} returned {type(value).__name__}, not an array of shape "
                         f"{shape}") from None
    if arr.shape != tuple(shape):
        cols = "nonzeros of tangent_pattern" if what in ("dfdq", "dfdqd") else "DOFs"
        raise ModelError(f"{name} returned shape {arr.shape}; expected {tuple(shape)} "
                         f"(time samples x {cols})")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        finite_in = np.isfinite(q[rows]).all() and np.isfinite(qd[rows]).all()
        if finite_in:
            kind = "NaN" if np.isnan(arr[bad]).any() else "inf"
            raise ModelError(f"{name} returned {kind} at {rows.size} of {arr.shape[0]} time "
                             f"samples for finite q and dq/dt (max |q| = "
                             f"{float(np.max(np.abs(q[rows]))):.6g} there)")
    return arr


def force(system, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The checked :meth:`~contband.systems._base.System.nonlinear_force`."""
    return checked(system, "nonlinear_force", call(system, "nonlinear_force", q, qd),
                   q.shape, q, qd)


def tangent(system, q: np.ndarray, qd: np.ndarray, nnz: int):
    """The checked :meth:`~contband.systems._base.System.nonlinear_tangent`."""
    out = call(system, "nonlinear_tangent", q, qd)
    if not isinstance(out, tuple) or len(out) != 2:
        raise ModelError(f"{_where(system, 'nonlinear_tangent')} must return a pair "
                         f"(dfdq, dfdqd or None), got {type(out).__name__}")
    shape = (q.shape[0], nnz)
    dfdq = checked(system, "nonlinear_tangent", out[0], shape, q, qd, "dfdq")
    dfdqd = None if out[1] is None else checked(system, "nonlinear_tangent", out[1], shape,
                                                q, qd, "dfdqd")
    model_checks.check_tangent(system, q, qd, dfdq, dfdqd)  # once per model: exact?
    return dfdq, dfdqd


def matrices(system, **arrays) -> None:
    """Refuse linear matrices of the wrong shape or with NaN/inf (once, on construction).

    ``arrays``: the matrices by method name (``mass=M, damping=C, ...``), as returned.
    """
    n = system.n_dof
    for method, a in arrays.items():
        shape = getattr(a, "shape", None)
        if shape != (n, n):
            raise ModelError(f"{_where(system, method)} returned shape {shape}; expected "
                             f"({n}, {n}) (n_dof = {n})")
        data = a.data if hasattr(a, "nnz") else np.asarray(a)
        if not np.all(np.isfinite(data)):
            raise ModelError(f"{_where(system, method)} has NaN or inf entries")
    rows, cols = (np.asarray(v) for v in system.tangent_pattern)
    if rows.shape != cols.shape or rows.ndim != 1 or (rows.size and (
            rows.min() < 0 or cols.min() < 0 or rows.max() >= n or cols.max() >= n)):
        raise ModelError(f"{_where(system, 'tangent_pattern')} must be two equal-length "
                         f"index arrays in 0..{n - 1}")
    model_checks.excitations(system, call(system, "excitation"))


def parameter_derivatives(system, name: str, q, qd):
    """The checked ``linear_derivative(name)`` and ``nonlinear_force_derivative``.

    ``q``, ``qd``: the time samples (None for a linear model: no force derivative).
    """
    der = call(system, "linear_derivative", name)
    model_checks.linear_derivative(system, name, der)
    if q is None:
        return der, None
    dfn = call(system, "nonlinear_force_derivative", name, q, qd)
    if dfn is not None:
        dfn = checked(system, "nonlinear_force_derivative", dfn, q.shape, q, qd, repr(name))
    return der, dfn
