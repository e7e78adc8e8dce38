"""Checked symmetric solves, the normwise backward error, and ARPACK's start vector."""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.errors import SingularJacobianError

log = logging.getLogger("contband")


#: Largest accepted normwise backward error of :func:`solve_symmetric` (measured: at most
#: 1.6e-13 for the symmetric factorization of the paper's closed-box fluid, 3e-16 pivoted).
BACKWARD_TOL = 1e-10


def backward_error(a, x: np.ndarray, b: np.ndarray) -> float:
    r"""Normwise backward error of ``x`` for :math:`Ax = b`, worst column (Rigal and Gaches).

    :math:`\eta = \max_j \|Ax_j - b_j\|_\infty / (\|A\|_\infty\|x_j\|_\infty +
    \|b_j\|_\infty)`: the smallest relative perturbation of ``A`` and ``b`` that ``x``
    solves exactly.
    """
    r = a @ x - b
    norm_a = float(abs(a).sum(axis=1).max()) if sp.issparse(a) else float(
        np.abs(a).sum(axis=1).max())
    r, x, b = (np.asarray(v).reshape(v.shape[0], -1) for v in (r, x, b))
    den = norm_a * np.abs(x).max(axis=0) + np.abs(b).max(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        eta = np.abs(r).max(axis=0) / den
    eta = np.where(den > 0, eta, 0.0)
    return float(eta.max()) if np.all(np.isfinite(eta)) else float("inf")


def solve_symmetric(a, b: np.ndarray, what: str = "the matrix",
                    tol: float = BACKWARD_TOL) -> np.ndarray:
    """Solve :math:`Ax = b` for a sparse (complex) symmetric, possibly indefinite ``a``, checked.

    A symmetric ordering with diagonal pivots keeps the factorization fast and the
    symmetry, but without pivoting an indefinite matrix (the fluid above its first
    acoustic mode) can lose accuracy. So the normwise backward error is checked: above
    ``tol`` one step of iterative refinement is tried, then a partially pivoted LU;
    if that fails too, :class:`SingularJacobianError` names ``what``.
    """
    a = a.tocsc()
    if np.iscomplexobj(b) or np.iscomplexobj(a.data):  # a real LU cannot take a complex b
        a, b = a.astype(complex), np.asarray(b, dtype=complex)
    else:
        b = np.asarray(b, dtype=float)
    x = None
    try:
        lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        x = lu.solve(b)
        eta = backward_error(a, x, b)
        if eta > tol:  # one step of iterative refinement with the same factors
            x = x + lu.solve(b - a @ x)
            eta = backward_error(a, x, b)
    except RuntimeError:  # exactly singular pivot
        eta = float("inf")
    if eta <= tol:
        return x
    log.info("symmetric LU of %s: backward error %.1e; partial pivoting", what, eta)
    try:
        x = spla.splu(a).solve(b)
    except RuntimeError as exc:
        raise SingularJacobianError(f"{what} is singular ({exc})") from None
    eta = backward_error(a, x, b)
    if eta > tol:
        raise SingularJacobianError(
            f"{what} is numerically singular: backward error {eta:.1e} of the pivoted LU "
            f"exceeds {tol:g}")
    return x


def start_vector(n: int) -> np.ndarray:
    """A fixed generic start vector of ``n`` entries for ARPACK (``eigsh``/``eigs``' ``v0``).

    ARPACK's default start vector is random, from a generator that lives in the process:
    two calls on the same matrix return eigenvectors that differ by rounding (and sign),
    depending on how many ARPACK calls came before. Normal entries from a seeded
    generator are as generic (no symmetry class is missed) and the same in every call.
    """
    return np.random.default_rng(20090101).standard_normal(int(n))
