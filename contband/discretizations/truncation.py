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
        for j, k in enumerate(range(h + 1, k_max + 1)):
            z = K - (k * omega) ** 2 * M + 1j * k * omega * (C - xi * Me)
            if self.system.has_harmonic_operator:
                op = self.system.harmonic_operator(k, omega)
                if op is not None:
                    z = z + op[0]
            rk = 2.0 * c[j]  # complex amplitude a_k - i b_k of the residual
            try:
                if groups:
                    qk = -_eliminated_solve(sp.csr_matrix(z), rk, struct, groups,
                                            self.group_pencils(), (k * omega) ** 2)
                elif sp.issparse(z):
                    qk = -spla.spsolve(sp.csc_matrix(z), rk.astype(complex))
                else:
                    qk = -np.linalg.solve(z, rk)
            except (np.linalg.LinAlgError, RuntimeError):
                return float("inf")
            if not np.all(np.isfinite(qk)):
                return float("inf")
            total += float(np.vdot(qk, qk).real)
        return float(np.sqrt(total) / denom)


def _k_eps(h: int) -> int:
    """Highest harmonic of the :meth:`HarmonicBalance.epsilon2` estimate (at least H + 2)."""
    return max(2 * h, h + 2)


def _eliminated_solve(z, rk: np.ndarray, struct: np.ndarray, groups, pencils=(),
                      shift: float = 0.0) -> np.ndarray:
    """Structural part of :math:`z^{-1}r` for a load ``r`` on the structural DOFs only.

    The linear groups are eliminated one by one (a group that does not couple to the
    structure stays unloaded and is skipped): the Schur complement on ``struct``. A group
    whose block is its pencil's :math:`K - sM` at ``shift`` (undamped, no harmonic
    operator on it; checked to rounding) is solved through the pencil's eigenvectors
    (:mod:`contband._core.pencil`), else by a sparse LU.
    """
    zr = z[struct]
    schur = zr[:, struct].toarray().astype(complex)
    for i, g in enumerate(groups):
        z_gs = z[g][:, struct].tocsc()
        cols = np.flatnonzero(np.diff(z_gs.indptr))
        if not cols.size:
            continue
        rhs = z_gs[:, cols].toarray().astype(complex)
        zgg = z[g][:, g]
        solver = _pencil_solver(pencils[i] if i < len(pencils) else None, zgg, shift)
        x = (solver.solve(rhs) if solver is not None else
             spla.splu(zgg.tocsc().astype(complex)).solve(rhs))
        schur[:, cols] -= zr[:, g] @ x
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
