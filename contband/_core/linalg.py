"""Linear solves shared by the correctors: dense or sparse LU with the sign of the determinant."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.errors import SingularJacobianError


def _permutation_parity(perm: np.ndarray) -> int:
    """+1 for an even permutation, -1 for an odd one (cycle count)."""
    perm = np.asarray(perm)
    seen = np.zeros(perm.size, dtype=bool)
    cycles = 0
    for i in range(perm.size):
        if not seen[i]:
            cycles += 1
            j = i
            while not seen[j]:
                seen[j] = True
                j = perm[j]
    return 1 if (perm.size - cycles) % 2 == 0 else -1


class Factorization:
    """LU factorization of a square matrix (dense LAPACK or sparse SuperLU).

    Parameters
    ----------
    a
        Dense array or scipy sparse matrix.
    blocks
        Optional, sparse only: index blocks on which ``a`` is block diagonal (no entries
        between two blocks), e.g. the pressures of each harmonic of a linear fluid. The
        matrix is then factorized by block elimination, see :class:`BlockSchur`.

    Raises
    ------
    SingularJacobianError
        If the matrix is exactly singular or contains non-finite entries.
    """

    def __init__(self, a, blocks=None) -> None:
        self.sparse = sp.issparse(a)
        self._schur = None
        if self.sparse and blocks:
            self._schur = BlockSchur(a, blocks)
            return
        if self.sparse:
            a = sp.csc_matrix(a)
            if not np.all(np.isfinite(a.data)):
                raise SingularJacobianError("the Jacobian contains NaN or inf")
            try:
                self._lu = spla.splu(a)
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise SingularJacobianError(str(exc)) from None
            diag = self._lu.U.diagonal()
        else:
            a = np.asarray(a, dtype=float)
            if not np.all(np.isfinite(a)):
                raise SingularJacobianError("the Jacobian contains NaN or inf")
            with warnings.catch_warnings():
                # an exactly singular factor is reported below as SingularJacobianError
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                self._lu = sla.lu_factor(a, check_finite=False)
            diag = np.diag(self._lu[0])
        if np.any(diag == 0.0):
            raise SingularJacobianError("the Jacobian is exactly singular")
        self._diag = diag

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`A x = b`."""
        if self._schur is not None:
            return self._schur.solve(b)
        if self.sparse:
            return self._lu.solve(np.asarray(b, dtype=float))
        return sla.lu_solve(self._lu, b, check_finite=False)

    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det A` (from the LU factors and the permutations)."""
        if self._schur is not None:
            return self._schur.det_sign
        s = int(np.prod(np.sign(self._diag)))
        if self.sparse:
            return s * _permutation_parity(self._lu.perm_r) * _permutation_parity(self._lu.perm_c)
        piv = self._lu[1]
        swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
        return s * (-1 if swaps % 2 else 1)


def _sparse_lu(a, symmetric: bool):
    """SuperLU; a symmetric ordering with diagonal pivots when ``a`` is symmetric."""
    try:
        if symmetric:
            return spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                             options={"SymmetricMode": True})
        return spla.splu(a)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularJacobianError(str(exc)) from None


def _is_symmetric(a, tol: float = 1e-13) -> bool:
    d = abs(a - a.T)
    return d.nnz == 0 or d.max() <= tol * abs(a).max()


class BlockSchur:
    r"""Block elimination for a sparse matrix with a block-diagonal part.

    With :math:`P` the union of ``blocks`` and :math:`R` the rest (small: the unknowns
    that couple everything, e.g. the structure, the frequency and the bordering row),

    .. math:: A = \begin{bmatrix} A_{PP} & A_{PR} \\ A_{RP} & A_{RR}\end{bmatrix},\qquad
              \Sigma = A_{RR} - A_{RP}A_{PP}^{-1}A_{PR},

    :math:`A_{PP}` block diagonal. Each block is factorized on its own. A pair block
    ``(c, s)`` whose matrix has the harmonic form :math:`[[A, B], [-B, A]]` (the cosine and
    sine rows of a linear time-invariant operator) is factorized as the complex
    :math:`A + iB` of half the size (:math:`\det = |\det(A + iB)|^2 > 0`). The Schur
    complement :math:`\Sigma` is dense and only as large as :math:`R`. Exact: no
    approximation is made, only the order of elimination differs from a plain LU.

    Parameters
    ----------
    a
        Square scipy sparse matrix.
    blocks
        Sequence of index arrays (a real block) or pairs ``(c, s)`` of index arrays (a
        cosine/sine pair), disjoint; ``a`` must have no entries between different blocks.
    """

    def __init__(self, a, blocks) -> None:
        a = sp.csr_matrix(a)
        if not np.all(np.isfinite(a.data)):
            raise SingularJacobianError("the Jacobian contains NaN or inf")
        n = a.shape[0]
        in_p = np.zeros(n, dtype=bool)
        self._blocks = []
        sign = 1
        for blk in blocks:
            if isinstance(blk, tuple):
                c, s_ = (np.asarray(i) for i in blk)
                idx = np.concatenate([c, s_])
            else:
                c, s_, idx = np.asarray(blk), None, np.asarray(blk)
            in_p[idx] = True
            rows = a[idx]
            if s_ is not None:
                aa, bb = rows[:c.size][:, c], rows[:c.size][:, s_]
                scale = max(abs(aa).max(), abs(bb).max(), 1e-300)
                harmonic = (abs(rows[c.size:][:, s_] - aa).max() <= 1e-13 * scale
                            and abs(rows[c.size:][:, c] + bb).max() <= 1e-13 * scale)
                if harmonic:
                    z = (aa + 1j * bb).tocsc()
                    lu = _sparse_lu(z, _is_symmetric(z))
                    self._blocks.append(("pair", c, s_, idx, lu))
                    continue
            m = rows[:, idx].tocsc()
            lu = _sparse_lu(m, _is_symmetric(m))
            diag = lu.U.diagonal()
            if np.any(diag == 0.0):
                raise SingularJacobianError("the Jacobian is exactly singular")
            sign *= int(np.prod(np.sign(diag))) * _permutation_parity(lu.perm_r) \
                * _permutation_parity(lu.perm_c)
            self._blocks.append(("real", c, s_, idx, lu))
        self._r = np.flatnonzero(~in_p)
        r = self._r
        self._a_rp = a[r]  # rows of R; its P columns are used block by block
        schur = self._a_rp[:, r].toarray()
        self._x = []
        for blk in self._blocks:
            idx = blk[3]
            a_pr = a[idx][:, r].tocsc()
            nz = np.flatnonzero(np.diff(a_pr.indptr))  # R columns that reach this block
            x = self._block_solve(blk, a_pr[:, nz].toarray())
            a_rb = self._a_rp[:, idx]
            schur[:, nz] -= a_rb @ x
            self._x.append((nz, x, a_rb))
        if not np.all(np.isfinite(schur)):
            raise SingularJacobianError("the Schur complement is not finite")
        self._schur = Factorization(schur)
        self.det_sign = sign * self._schur.det_sign

    @staticmethod
    def _block_solve(blk, b: np.ndarray) -> np.ndarray:
        kind, c, s_, idx, lu = blk
        if kind == "real":
            return lu.solve(b)
        nc = c.size
        z = lu.solve(b[:nc] - 1j * b[nc:])  # z = x_c - i x_s
        return np.concatenate([z.real, -z.imag])

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`A x = b` (``b`` of shape ``(n,)`` or ``(n, k)``)."""
        b = np.asarray(b, dtype=float)
        vec = b.ndim == 1
        b2 = b[:, None] if vec else b
        x = np.empty_like(b2)
        rhs = b2[self._r].copy()
        ys = []
        for blk, (_, _, a_rb) in zip(self._blocks, self._x):
            y = self._block_solve(blk, b2[blk[3]])
            rhs -= a_rb @ y
            ys.append(y)
        xr = self._schur.solve(rhs)
        x[self._r] = xr
        for blk, (nz, xb, _), y in zip(self._blocks, self._x, ys):
            x[blk[3]] = y - xb @ xr[nz]
        return x[:, 0] if vec else x


def bordered(j_u, j_lam: np.ndarray, row: np.ndarray):
    """The augmented matrix :math:`[[J_u, J_\\lambda], [c^T]]` (dense or sparse like ``j_u``)."""
    if sp.issparse(j_u):
        n = j_u.shape[0]
        return sp.bmat([[j_u, sp.csr_matrix(j_lam[:, None])],
                        [sp.csr_matrix(row[None, :n]), sp.csr_matrix(row[None, n:])]],
                       format="csc")
    n = j_u.shape[0]
    a = np.empty((n + 1, n + 1))
    a[:n, :n] = j_u
    a[:n, n] = j_lam
    a[n] = row
    return a
