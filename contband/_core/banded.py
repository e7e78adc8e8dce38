r"""LU of a block-tridiagonal matrix with a dense border, with the sign of its determinant.

An FE model's harmonic-balance Jacobian, with the DOFs in breadth-first levels of their
coupling and all harmonics of a DOF together (``HarmonicBalance.factor_order`` and
``factor_levels``), couples each level only to the levels next to it: it is block
tridiagonal with dense blocks of (DOFs of the level) x (2H + 1) unknowns. The unknowns after
the last level (the frequency, the EPMC damping, the continuation's bordering row) couple to
everything: a dense border of ``m`` rows and columns,

.. math::

    A = \begin{bmatrix} D_0 & U_0 & & & B_0\\ L_1 & D_1 & U_1 & & B_1\\
        & \ddots & \ddots & \ddots & \vdots\\ & & L_{N-1} & D_{N-1} & B_{N-1}\\
        C_0 & C_1 & \cdots & C_{N-1} & E \end{bmatrix}.

The levels are eliminated in order and the last level together with the border (a dense
block, pivoted freely), so a singular :math:`J_x` (free vibration: the phase direction)
is no obstacle as long as the border makes :math:`A` regular. Two eliminations:

``block``
    Block LU, pivoting inside each diagonal block :math:`\tilde D_k` (LAPACK getrf):
    :math:`\tilde D_{k+1} = D_{k+1} - L_{k+1}\tilde D_k^{-1}U_k`. About half the work of a
    band LU; stable while the Schur complements do not grow, which is monitored (the growth
    of :math:`\tilde D` and of :math:`L_{k+1}\tilde D_k^{-1}U_k` over :math:`\max|A|`).
``pivoted``
    Partial pivoting over the rows of two levels (the tall panel of a band LU, what LAPACK
    gbtrf does, with the fill of one more level): taken when the block LU's growth exceeds
    :data:`BLOCK_GROWTH`.

The work is :math:`O(\sum_k b_k^3)` for levels of :math:`b_k` unknowns instead of
:math:`O(n^3)`, in LAPACK/BLAS calls on dense blocks (no Python loop over unknowns).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.blas as blas
import scipy.linalg.lapack as lapack
import scipy.sparse as sp

from contband._core.errors import SingularJacobianError

_GETRF, _GETRS, _LASWP = lapack.dgetrf, lapack.dgetrs, lapack.dlaswp
_TRSM, _GEMM = blas.dtrsm, blas.dgemm

#: Growth of the block LU (over max|A|) above which the pivoted elimination is used.
BLOCK_GROWTH = 1e3
#: Growth of the pivoted elimination above which it is given up (a plain LU is used).
PIVOTED_GROWTH = 1e8


def _sign(lu: np.ndarray, piv: np.ndarray) -> int:
    """Sign of the determinant from getrf's factors and (0-based) pivots."""
    d = np.diagonal(lu)
    s = -1 if np.count_nonzero(d < 0) % 2 else 1
    return -s if np.count_nonzero(piv != np.arange(piv.size)) % 2 else s


def _getrf(a: np.ndarray):
    lu, piv, info = _GETRF(a, overwrite_a=1)
    if info > 0:
        raise SingularJacobianError("a diagonal block is exactly singular")
    return lu, piv


class LevelPattern:
    """Where each entry of a CSR matrix goes in the level blocks (computed once per pattern).

    Block row ``k`` is stored as a Fortran-order slab of its ``b_k`` rows over the columns
    of levels ``k - 1, k, k + 1`` and the border; the border rows as one ``m x n`` array.

    Parameters
    ----------
    a
        CSR matrix (only its pattern is used).
    order
        Permutation of the unknowns: the levels in turn, then the border.
    sizes
        Unknowns per level (their sum ``N <= n``; the ``m = n - N`` others are the border).

    Raises
    ------
    ValueError
        If the matrix couples two levels that are not neighbours.
    """

    _cache: dict = {}

    def __init__(self, a: sp.csr_matrix, order: np.ndarray, sizes) -> None:
        n = a.shape[0]
        sizes = np.asarray(sizes, dtype=np.int64)
        self.n, self.sizes = n, sizes
        self.m = m = n - int(sizes.sum())
        self.N = big = n - m
        self.levels = nl = sizes.size
        self.starts = st = np.concatenate([[0], np.cumsum(sizes)])
        inv = np.empty(n, dtype=np.int64)
        inv[order] = np.arange(n)
        rows = inv[np.repeat(np.arange(n), np.diff(a.indptr))]
        cols = inv[a.indices]
        level = np.full(n, nl, dtype=np.int64)
        level[:big] = np.repeat(np.arange(nl), sizes)
        lr, lc = level[rows], level[cols]
        if np.any((lr < nl) & (lc < nl) & (np.abs(lr - lc) > 1)):
            raise ValueError("the matrix couples levels that are not neighbours")
        b = np.concatenate([[0], sizes, [0]])  # b[k + 1] = size of level k (0 outside)
        self.widths = w = b[:-2] + b[1:-1] + b[2:] + m
        self.offsets = off = np.concatenate([[0], np.cumsum(w * sizes)])
        pos = np.empty(rows.size, dtype=np.int64)
        border = lr == nl
        pos[border] = off[-1] + (rows[border] - big) + cols[border] * m
        k = lr[~border]
        rr, cc, kc = rows[~border] - st[k], cols[~border], lc[~border]
        first = st[np.maximum(k - 1, 0)]  # first column of the slab
        c = np.where(kc == nl, w[k] - m + (cc - big), cc - first)
        pos[~border] = off[k] + c * sizes[k] + rr
        self.positions = pos
        self.total = int(off[-1]) + m * n
        self.key = (a.indptr.copy(), a.indices.copy(), np.asarray(order).copy(), sizes.copy())
        self._shared = a.indices  # read-only index arrays (a bordered Jacobian's) are shared
        # scratch of the slabs: only pattern positions are ever written (the eliminations
        # copy what they change elsewhere), so the zeros stay zeros between matrices
        self._scratch = np.zeros(self.total)

    def matches(self, a: sp.csr_matrix, order: np.ndarray, sizes) -> bool:
        same = a.indices is self._shared and not a.indices.flags.writeable or (
            np.array_equal(self.key[0], a.indptr) and np.array_equal(self.key[1], a.indices))
        return same and np.array_equal(self.key[2], order) and np.array_equal(self.key[3],
                                                                               sizes)

    @classmethod
    def of(cls, a: sp.csr_matrix, order: np.ndarray, sizes) -> LevelPattern:
        """The (cached) pattern of ``a`` in ``order`` and ``sizes``."""
        k = (a.shape[0], a.nnz, len(sizes))
        hit = cls._cache.get(k)
        if hit is None or not hit.matches(a, order, sizes):
            if len(cls._cache) > 16:
                cls._cache.clear()
            hit = cls._cache[k] = cls(a, order, sizes)
        return hit

    def blocks(self, data: np.ndarray):
        """Slabs ``[rows of level k x (levels k-1..k+1, border)]`` and the border rows.

        Views of the pattern's scratch: valid until the next call.
        """
        buf = self._scratch
        buf[self.positions] = data
        off, w, s = self.offsets, self.widths, self.sizes
        slabs = [buf[off[k]:off[k + 1]].reshape(w[k], s[k]).T for k in range(self.levels)]
        border = buf[off[-1]:].reshape(self.n, self.m).T
        return slabs, border


class BlockTridiagonalLU:
    """Factorization of a sparse matrix that is block tridiagonal on levels, with a border.

    Parameters
    ----------
    a
        CSR matrix.
    order
        The levels' unknowns in turn, then the border (length ``n``).
    sizes
        Unknowns per level (see :class:`LevelPattern`).
    method
        ``"block"``, ``"pivoted"`` or ``"auto"`` (block, pivoted if it grows).

    Raises
    ------
    SingularJacobianError
        If a pivot is exactly zero or the pivoted elimination grows beyond
        :data:`PIVOTED_GROWTH` (use a plain LU then).
    """

    def __init__(self, a: sp.csr_matrix, order: np.ndarray, sizes, method: str = "auto"):
        self.pattern = p = LevelPattern.of(a, order, sizes)
        self.order = np.asarray(order)
        amax = float(np.abs(a.data).max(initial=0.0))  # NaN and inf propagate
        if not np.isfinite(amax):
            raise SingularJacobianError("the Jacobian contains NaN or inf")
        self._amax = amax if amax > 0 else 1.0
        self.method = "block" if method == "auto" else method
        if self.method == "block":
            try:
                self._block(*p.blocks(a.data))
            except SingularJacobianError:
                self.growth = np.inf
            if method == "auto" and not self.growth <= BLOCK_GROWTH:
                self.method = "pivoted"
        if self.method == "pivoted":
            self._pivoted(*p.blocks(a.data))
            if not self.growth <= PIVOTED_GROWTH:
                raise SingularJacobianError(
                    f"the level elimination grows by {self.growth:.1e}")

    # -- block LU ------------------------------------------------------------------------
    def _block(self, slabs, border) -> None:
        p = self.pattern
        s, st, m, big, nl = p.sizes, p.starts, p.m, p.N, p.levels
        c = np.array(border, order="F")  # updated: a copy, not the pattern's scratch
        steps, sign, growth = [], 1, 1.0
        d = np.array(slabs[0][:, :s[0]], order="F")
        cols = slabs[0][:, slabs[0].shape[1] - m:]  # the border columns of the level
        for k in range(nl - 1):
            bk, b1 = s[k], s[k + 1]
            lo = s[k - 1] if k else 0
            lu, piv = _getrf(d)
            sign *= _sign(lu, piv)
            rhs = np.empty((bk, b1 + m), order="F")
            rhs[:, :b1] = slabs[k][:, lo + bk:lo + bk + b1]
            rhs[:, b1:] = cols
            x, _ = _GETRS(lu, piv, rhs, overwrite_b=1)
            nxt = slabs[k + 1]
            low = np.empty((b1 + m, bk), order="F")
            low[:b1] = nxt[:, :bk]
            low[b1:] = c[:, st[k]:st[k + 1]]
            upd = low @ x
            d = nxt[:, bk:bk + b1] - upd[:b1, :b1]
            cols = nxt[:, nxt.shape[1] - m:] - upd[:b1, b1:]
            if m:
                c[:, st[k + 1]:st[k + 2]] -= upd[b1:, :b1]
                c[:, big:] -= upd[b1:, b1:]
            growth = max(growth, np.abs(d).max(initial=0.0) / self._amax,
                         np.abs(x).max(initial=0.0) * np.abs(low).max(initial=0.0)
                         / self._amax)
            steps.append((lu, piv, x, low))
        self._final(d, cols, c[:, st[nl - 1]:], sign, growth)
        self._steps = steps

    def _final(self, d, b_last, c_last, sign: int, growth: float) -> None:
        """Dense LU of the last level with the border (pivoted freely)."""
        bk = d.shape[0]
        f = np.empty((bk + self.pattern.m,) * 2, order="F")
        f[:bk, :bk] = d
        f[:bk, bk:] = b_last
        f[bk:] = c_last
        lu, piv = _getrf(f)
        self._last = (lu, piv)
        self._sign = sign * _sign(lu, piv)
        self.growth = growth

    # -- pivoted (band) LU -----------------------------------------------------------------
    def _pivoted(self, slabs, border) -> None:
        p = self.pattern
        s, st, m, big, nl = p.sizes, p.starts, p.m, p.N, p.levels
        c = np.array(border, order="F")
        steps, sign, growth = [], 1, 1.0
        cur = slabs[0]  # rows of the current level over levels k, k+1 and the border
        for k in range(nl - 1):
            bk, b1 = s[k], s[k + 1]
            b2 = s[k + 2] if k + 2 < nl else 0
            width = bk + b1 + b2 + m
            panel = np.zeros((bk + b1, width), order="F")
            panel[:bk, :bk + b1] = cur[:, :bk + b1]
            panel[:bk, width - m:] = cur[:, cur.shape[1] - m:]
            panel[bk:] = slabs[k + 1]
            lu, piv = _getrf(panel[:, :bk])
            sign *= _sign(lu[:bk], piv)
            right = _LASWP(panel[:, bk:], piv, overwrite_a=1)
            top = _TRSM(1.0, lu[:bk], right[:bk], lower=1, diag=1)
            cur = _GEMM(-1.0, lu[bk:], top, 1.0, right[bk:], overwrite_c=1)
            lc = None
            if m:
                lc = _TRSM(1.0, lu[:bk], c[:, st[k]:st[k + 1]], side=1, lower=0)
                s0 = st[k + 1]
                upd = lc @ top
                c[:, s0:s0 + b1 + b2] -= upd[:, :b1 + b2]
                c[:, big:] -= upd[:, b1 + b2:]
            growth = max(growth, np.abs(top).max(initial=0.0) / self._amax,
                         np.abs(lu[:bk]).max(initial=0.0) / self._amax)
            steps.append((lu, piv, top, lc))
        self._final(cur[:, :s[nl - 1]], cur[:, cur.shape[1] - m:], c[:, st[nl - 1]:], sign,
                    growth)
        self._steps = steps

    # -- solves ----------------------------------------------------------------------------
    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det A` (block pivots and the final block's LU)."""
        return self._sign

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`Ax = b` (``b`` of shape ``(n,)`` or ``(n, k)``)."""
        b = np.asarray(b, dtype=float)
        y = np.array(b[self.order].reshape(self.pattern.n, -1), order="F")
        if self.method == "block":
            self._solve_block(y)
        else:
            self._solve_pivoted(y)
        x = np.empty_like(y)
        x[self.order] = y
        return x.reshape(b.shape)

    def _solve_block(self, y: np.ndarray) -> None:
        p = self.pattern
        s, st, big = p.sizes, p.starts, p.N
        for k, (lu, piv, _, low) in enumerate(self._steps):
            yk, _ = _GETRS(lu, piv, y[st[k]:st[k + 1]])
            y[st[k]:st[k + 1]] = yk
            t = low @ yk
            y[st[k + 1]:st[k + 2]] -= t[:s[k + 1]]
            y[big:] -= t[s[k + 1]:]
        self._solve_last(y)
        for k in range(len(self._steps) - 1, -1, -1):
            x = self._steps[k][2]
            y[st[k]:st[k + 1]] -= x @ np.concatenate([y[st[k + 1]:st[k + 2]], y[big:]])

    def _solve_last(self, y: np.ndarray) -> None:
        i = self.pattern.starts[-2]
        y[i:], _ = _GETRS(*self._last, y[i:])

    def _solve_pivoted(self, y: np.ndarray) -> None:
        p = self.pattern
        s, st, big, m = p.sizes, p.starts, p.N, p.m
        for k, (lu, piv, _, lc) in enumerate(self._steps):
            bk = s[k]
            seg = _LASWP(y[st[k]:st[k + 2]], piv)
            seg[:bk] = _TRSM(1.0, lu[:bk], seg[:bk], lower=1, diag=1)
            seg[bk:] -= lu[bk:] @ seg[:bk]
            y[st[k]:st[k + 2]] = seg
            if m:
                y[big:] -= lc @ seg[:bk]
        self._solve_last(y)
        nl = p.levels
        for k in range(nl - 2, -1, -1):
            lu, _, top, _ = self._steps[k]
            s0 = st[k + 1]
            s1 = st[k + 3] if k + 3 <= nl else big
            right = np.concatenate([y[s0:s1], y[big:]])
            y[st[k]:s0] = _TRSM(1.0, lu[:s[k]], y[st[k]:s0] - top @ right, lower=0)


def block_cost(sizes, n: int) -> float:
    """Flops of the block LU on levels ``sizes`` (``n`` unknowns in all) over a dense LU's.

    Each level: getrf of its block, getrs with the next level and the border as right-hand
    sides, the Schur update; then the dense LU of the last level with the border. Below one
    the levels pay (before the cost of the LAPACK calls).
    """
    b = np.asarray(sizes, dtype=float)
    m = n - b.sum()
    bk, r = b[:-1], b[1:] + m
    work = np.sum(2.0 / 3.0 * bk**3 + 2.0 * bk**2 * r + 2.0 * bk * r**2)
    work += 2.0 / 3.0 * (b[-1] + m) ** 3
    return float(work / (2.0 / 3.0 * float(n) ** 3))


def merge_levels(sizes, minimum: int) -> np.ndarray:
    """Merge consecutive levels until each has at least ``minimum`` unknowns.

    Merged neighbours stay block tridiagonal; fewer, larger blocks trade flops for fewer
    LAPACK calls (each costs about as much as a 50^3 block's arithmetic).
    """
    out, acc = [], 0
    for b in sizes:
        acc += int(b)
        if acc >= minimum:
            out.append(acc)
            acc = 0
    if acc:
        if out:
            out[-1] += acc
        else:
            out.append(acc)
    return np.asarray(out, dtype=np.int64)
