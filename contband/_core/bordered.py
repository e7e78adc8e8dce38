"""Bordered matrices: a Jacobian with columns and rows appended, and its last row replaced.

E.g. the augmented Jacobian :math:`[J_u\\ J_\\lambda;\\ c^T]` of a corrector; dense, or CSR
like the Jacobian, built in one vectorised pass per pattern.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contband._core.errors import SingularJacobianError


def bordered(j_u, j_lam: np.ndarray, row: np.ndarray):
    """The augmented matrix :math:`[[J_u, J_\\lambda], [c^T]]` (dense, or CSR like ``j_u``)."""
    if sp.issparse(j_u):
        return append_borders(j_u, np.asarray(j_lam, dtype=float)[:, None],
                              np.asarray(row, dtype=float)[None, :])
    n = j_u.shape[0]
    a = np.empty((n + 1, n + 1))
    a[:n, :n] = j_u
    a[:n, n] = j_lam
    a[n] = row
    return a


def append_borders(j, cols: np.ndarray, rows: np.ndarray) -> sp.csr_matrix:
    """CSR of ``[[J, cols], [rows]]``: sparse ``J`` (n x n), dense ``cols``, ``rows``.

    ``cols`` is n x m and ``rows`` m x (n + m). Built in one vectorised pass
    (``scipy.sparse.bmat`` costs several times more on HB Jacobians); the positions are
    computed once per pattern of ``J`` (:class:`_BorderedPattern`). The values are the
    first ``nnz`` of a buffer with a zero after them (:func:`zero_slot`).
    """
    j = j if isinstance(j, sp.csr_matrix) else sp.csr_matrix(j)
    p = _BorderedPattern.of(j, cols.shape[1])
    buf = np.empty(p.size + 1)
    buf[-1] = 0.0
    data = buf[:p.size]
    data[p.mask] = j.data  # a boolean mask: about twice as fast as the positions
    data[p.ends] = cols
    data[p.tail:] = rows.ravel()
    return sp.csr_matrix((data, p.indices, p.indptr), shape=p.shape, copy=False)


def zero_slot(a: sp.csr_matrix) -> np.ndarray | None:
    """``a.data`` with a zero appended, without a copy where ``a`` was built with one.

    The matrices of :func:`append_borders` hold their values as the prefix of a buffer
    whose last entry is zero; None for any other matrix.
    """
    base = a.data.base
    if (isinstance(base, np.ndarray) and base.ndim == 1 and base.dtype == a.data.dtype
            and base.size == a.data.size + 1 and a.data.flags.c_contiguous
            and _address(base)[0] == _address(a.data)[0] and base[-1] == 0.0):
        return base
    return None


def _address(x: np.ndarray) -> tuple:
    return x.__array_interface__["data"][0], x.size


def _shared(j) -> bool:
    """Whether the CSR index arrays of ``j`` are read-only (shared by a pattern's matrices)."""
    return not (j.indptr.flags.writeable or j.indices.flags.writeable)


class _BorderedPattern:
    """Where ``J``'s entries and the borders go in ``[[J, cols], [rows]]`` (per pattern)."""

    _cache: dict = {}

    def __init__(self, j: sp.csr_matrix, m: int) -> None:
        n = j.shape[0]
        counts = np.diff(j.indptr)
        indptr = np.empty(n + m + 1, dtype=np.int64)
        indptr[0] = 0
        np.cumsum(counts + m, out=indptr[1:n + 1])
        indptr[n + 1:] = indptr[n] + (n + m) * np.arange(1, m + 1)
        self.size = size = int(indptr[-1])
        indices = np.empty(size, dtype=np.int32)
        shift = np.repeat(np.arange(n, dtype=np.int64) * m, counts)  # earlier rows' new ones
        pos = np.arange(j.nnz) + shift
        indices[pos] = j.indices
        self.mask = np.zeros(size, dtype=bool)
        self.mask[pos] = True  # J's entries, in order
        self.ends = indptr[1:n + 1, None] - m + np.arange(m)[None, :]  # each row's m new
        indices[self.ends] = n + np.arange(m)[None, :]
        self.tail = int(indptr[n])
        indices[self.tail:] = np.tile(np.arange(n + m, dtype=np.int32), m)
        if indptr[-1] <= np.iinfo(np.int32).max:
            indptr = indptr.astype(np.int32)
        self.indices, self.indptr = indices, indptr
        for a in (indices, indptr):
            a.flags.writeable = False  # shared by the matrices built on it
        self.shape = (n + m, n + m)
        self.key = (j.indptr.copy(), j.indices.copy())
        # read-only index arrays (a Jacobian's fixed pattern, held here): the same memory
        # again is the same pattern, without comparing it
        self.shared = (j.indptr, j.indices) if _shared(j) else None

    @classmethod
    def of(cls, j: sp.csr_matrix, m: int) -> _BorderedPattern:
        k = (j.shape[0], j.nnz, m)
        hit = cls._cache.get(k)
        if hit is not None and hit.shared is not None and _shared(j) and all(
                _address(x) == _address(y) and x.dtype == y.dtype
                for x, y in zip(hit.shared, (j.indptr, j.indices))):
            return hit
        if hit is None or not (np.array_equal(hit.key[0], j.indptr)
                               and np.array_equal(hit.key[1], j.indices)):
            if len(cls._cache) > 16:
                cls._cache.clear()
            hit = cls._cache[k] = cls(j, m)
        return hit


class RowUpdate:
    r"""A factorization of :math:`A` used for :math:`A'`, :math:`A` with its last row replaced.

    :math:`A' = A + e_n(r' - r)^T` (Sherman--Morrison): with :math:`t = A^{-1}e_n`,

    .. math:: A'^{-1}b = y - t\,\frac{r'^Ty - b_n}{r'^Tt},\quad y = A^{-1}b,\qquad
              \det A' = \det A\; r'^Tt.

    For a bordered Jacobian :math:`[J;\ r^T]` with :math:`t` the (unnormalised) tangent it
    changes the bordering row (e.g. to the new tangent) without a new factorization.

    Raises
    ------
    SingularJacobianError
        If :math:`|r'^Tt|` is below :math:`10^{-10}\|r'\|\|t\|` (nearly singular
        :math:`A'`).
    """

    def __init__(self, lu, t: np.ndarray, row: np.ndarray) -> None:
        self.lu, self.t, self.row = lu, np.asarray(t, dtype=float), np.asarray(row, float)
        self.denominator = float(self.row @ self.t)
        scale = float(np.linalg.norm(self.row) * np.linalg.norm(self.t))
        if not abs(self.denominator) > 1e-10 * scale:
            raise SingularJacobianError("the bordering row is (nearly) parallel to J's rows")

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`A'x = b`."""
        b = np.asarray(b, dtype=float)
        y = self.lu.solve(b)
        c = (self.row @ y - b[-1]) / self.denominator
        return y - np.multiply.outer(self.t, c)

    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det A'`."""
        return self.lu.det_sign * (1 if self.denominator > 0 else -1)
