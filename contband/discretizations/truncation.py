"""The truncation estimate :math:`\\varepsilon_2` of a harmonic-balance solution ([KL09] §4.3).

The harmonics beyond H that the residual of a converged state asks for, estimated with
the linear dynamic stiffness of each harmonic, relative to the retained ones.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.pencil import PENCIL_MATCH, PencilSolver
from contband.discretizations import _fft, _model


class TruncationEstimate:
    """:meth:`epsilon2` of :class:`~contband.discretizations.harmonic_balance.HarmonicBalance`.

    A mixin: it reads the discretization's matrices, transforms and sample counts.
    """

    def epsilon2(self, x: np.ndarray, omega: float, xi: float = 0.0) -> float:
        """Truncation estimate :math:`\\varepsilon_2`: relative size of the harmonics beyond H.

        The residual of the converged state has Fourier components at
        :math:`H < k \\le 2H` that the ansatz cannot balance. The harmonics that would
        balance them are estimated with the linear dynamic stiffness of harmonic ``k``,

        .. math::

            \\hat Q_k \\approx -\\left(K - k^2\\omega^2 M + ik\\omega(C - \\xi M)
            + Z_k(\\omega)\\right)^{-1} \\hat R_k, \\qquad
            \\varepsilon_2 = \\frac{\\left(\\sum_{H<k\\le 2H} |\\hat Q_k|^2\\right)^{1/2}}
                                 {\\left(\\sum_{1\\le k\\le H} |\\hat Q_k|^2\\right)^{1/2}},

        with :math:`|\\cdot|` the Euclidean norm over the DOFs and
        :math:`\\hat Q_k = a_k - ib_k`. This follows [KL09] §4.3 ("the magnitude of higher
        harmonic coefficients beyond the harmonic number"); the original definition of
        Narayanan and Sekar was not available (physics notes §2). The sum stops where the
        AFT is still unaliased for the system's polynomial degree. It becomes large near
        internal resonances, where those harmonics really matter.
        """
        X = self.coefficients(x)
        h = self.n_harmonics
        groups = self._linear_groups()
        # linear DOFs (e.g. pressures in Pa) are eliminated, not counted: the estimate is
        # that of the structure, the same as for a condensed formulation of the model
        struct = np.arange(self.n_dof)
        if groups:
            struct = np.setdiff1d(struct, np.concatenate(groups))
        denom = np.linalg.norm(X[1:, struct])
        if denom == 0.0 or not self.system.is_nonlinear:
            return 0.0
        # sampled finely enough that harmonics H < k <= k_max are unaliased, whatever
        # n_time the residual uses
        k_max = _k_eps(h)
        n_t = max(self.n_time, self._n_eps)
        n = self.n_dof
        both = self._to_time(np.concatenate([X, self._d @ X], axis=1), n_t)
        q, qd = both[:, :n], omega * both[:, n:]
        c = _fft.rfft(_model.force(self.system, q, qd))[h + 1: k_max + 1] / n_t
        M, C, K, Me = self._m, self._c, self._k, self._me
        if not (groups or self.system.has_harmonic_operator
                or any(sp.issparse(a) for a in (M, C, K, Me))):
            # dense and time-invariant: all harmonics in one batched solve
            k = np.arange(h + 1, k_max + 1, dtype=float)[:, None, None]
            z = K[None] - (k * omega) ** 2 * M[None] + 1j * k * omega * (C - xi * Me)[None]
            try:
                qk = np.linalg.solve(z, (2.0 * c)[..., None])
            except np.linalg.LinAlgError:
                return float("inf")
            total = float(np.vdot(qk, qk).real)
            return float(np.sqrt(total) / denom) if np.isfinite(total) else float("inf")
        total = 0.0
        # with linear groups: the sub-matrices of K, M and C - xi Me sliced once for all
        # the harmonics (slicing commutes with the combination, entry by entry)
        parts = _Parts((K, M, C - xi * Me), struct, groups) if groups else None
        for j, k in enumerate(range(h + 1, k_max + 1)):
            op = (self.system.harmonic_operator(k, omega)
                  if self.system.has_harmonic_operator else None)
            rk = 2.0 * c[j]  # complex amplitude a_k - i b_k of the residual
            try:
                if groups:
                    z = parts.at((k * omega) ** 2, 1j * k * omega,
                                 None if op is None else op[0])
                    qk = -_eliminated_solve(z, rk, struct, groups, self.group_pencils(),
                                            (k * omega) ** 2)
                    total += _finite_square(qk)
                    continue
                z = K - (k * omega) ** 2 * M + 1j * k * omega * (C - xi * Me)
                if op is not None:
                    z = z + op[0]
                if sp.issparse(z):
                    qk = -spla.spsolve(sp.csc_matrix(z), rk.astype(complex))
                else:
                    qk = -np.linalg.solve(z, rk)
            except (np.linalg.LinAlgError, RuntimeError):
                return float("inf")
            total += _finite_square(qk)
        return float(np.sqrt(total) / denom)


def _finite_square(qk: np.ndarray) -> float:
    """:math:`|q_k|^2`, inf if ``qk`` is not finite."""
    if not np.all(np.isfinite(qk)):
        return float("inf")
    return float(np.vdot(qk, qk).real)


class _Parts:
    """The sub-matrices on ``struct`` and the linear groups of :math:`K - sM + i\nu C'`.

    ``mats = (K, M, C')`` are sliced once; :meth:`at` combines the slices as
    :func:`_eliminated_solve` would slice the combined matrix (the same entries, the same
    arithmetic, an exact zero dropped alike).
    """

    def __init__(self, mats, struct: np.ndarray, groups) -> None:
        self.struct, self.groups = struct, groups
        self.slices = [self.slice(a) for a in mats]

    def slice(self, a) -> dict:
        a = sp.csr_matrix(a)
        ar = a[self.struct]
        return {("r", "r"): ar[:, self.struct],
                **{(i, "r"): a[g][:, self.struct] for i, g in enumerate(self.groups)},
                **{(i, i): a[g][:, g] for i, g in enumerate(self.groups)},
                **{("r", i): ar[:, g] for i, g in enumerate(self.groups)}}

    def at(self, s: float, nu: complex, op=None) -> dict:
        """The sub-matrices of :math:`K - sM + \nu C'` (``+ op``)."""
        k, m, c = self.slices
        o = None if op is None else self.slice(op)
        out = {}
        for key in k:
            z = k[key] - s * m[key] + nu * c[key]
            out[key] = z if o is None else z + o[key]
        return out


def _k_eps(h: int) -> int:
    """Highest harmonic of the :meth:`HarmonicBalance.epsilon2` estimate (at least H + 2)."""
    return max(2 * h, h + 2)


def _eliminated_solve(z, rk: np.ndarray, struct: np.ndarray, groups, pencils=(),
                      shift: float = 0.0) -> np.ndarray:
    """Structural part of :math:`z^{-1}r` for a load ``r`` on the structural DOFs only.

    ``z`` is a sparse matrix or its sub-matrices (:meth:`_Parts.at`).
    The linear groups are eliminated one by one (a group that does not couple to the
    structure stays unloaded and is skipped): the Schur complement on ``struct``. A group
    whose block is its pencil's :math:`K - sM` at ``shift`` (undamped, no harmonic
    operator on it; checked to rounding) is solved through the pencil's eigenvectors
    (:mod:`contband._core.pencil`), else by a sparse LU.
    """
    if not isinstance(z, dict):  # the sub-matrices as _Parts.at gives them
        z = _Parts((), struct, groups).slice(z)
    schur = z["r", "r"].toarray().astype(complex)
    for i in range(len(groups)):
        z_gs = z[i, "r"].tocsc()
        cols = np.flatnonzero(np.diff(z_gs.indptr))
        if not cols.size:
            continue
        rhs = z_gs[:, cols].toarray().astype(complex)
        zgg = z[i, i]
        solver = _pencil_solver(pencils[i] if i < len(pencils) else None, zgg, shift)
        x = (solver.solve(rhs) if solver is not None else
             spla.splu(zgg.tocsc().astype(complex)).solve(rhs))
        schur[:, cols] -= z["r", i] @ x
    return np.linalg.solve(schur, rk[struct])


def _pencil_solver(pencil, zgg, shift: float):
    """A :class:`~contband._core.pencil.PencilSolver` of ``zgg`` if it is ``K - shift M``."""
    if pencil is None or pencil.eig() is None or np.any(zgg.data.imag):
        return None
    diff = zgg.real - (pencil.k - shift * pencil.m)
    scale = abs(zgg).max()
    if diff.nnz and abs(diff).max() > PENCIL_MATCH * scale:
        return None
    lam, phi = pencil.eig()
    return PencilSolver(lam, phi, shift)
