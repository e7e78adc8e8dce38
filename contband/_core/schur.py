"""Where the sub-matrices of a block elimination sit in a CSR matrix (once per pattern).

:class:`~contband._core.linalg.BlockSchur` eliminates blocks of a sparse matrix (the
pressures of each harmonic of a linear fluid) and needs, for every matrix of a branch,
the same sub-matrices: the blocks, their couplings to the rest ``R`` and ``A_RR``. They are
gathers of the CSR values at positions that depend only on the pattern and the block list,
computed here once (scipy's sparse slicing, conversions and symmetry tests cost several
times the LUs of the blocks otherwise).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def _csc(rows, cols, shape):
    """``(order, indices, indptr)``: entries ``(rows, cols)`` sorted into a CSC structure."""
    order = np.lexsort((rows, cols))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=shape[1]))])
    return order, rows[order].astype(np.int32), indptr.astype(np.int32)


def _csr(rows, cols, shape):
    """``(order, indices, indptr)``: entries ``(rows, cols)`` sorted into a CSR structure."""
    order = np.lexsort((cols, rows))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=shape[0]))])
    return order, cols[order].astype(np.int32), indptr.astype(np.int32)


def _aligned(keys_a, ents_a, keys_b, ents_b, zero: int):
    """The union of two entry sets' keys and each set's entries on it (``zero``: none)."""
    union = np.union1d(keys_a, keys_b)
    ga = np.full(union.size, zero, dtype=np.int64)
    gb = np.full(union.size, zero, dtype=np.int64)
    ga[np.searchsorted(union, keys_a)] = ents_a
    gb[np.searchsorted(union, keys_b)] = ents_b
    return union, ga, gb


def _address(x: np.ndarray) -> tuple:
    return x.__array_interface__["data"][0], x.size, x.dtype.str


def _shared(a) -> bool:
    """Whether the CSR index arrays of ``a`` are read-only (shared by a pattern's matrices)."""
    return not (a.indptr.flags.writeable or a.indices.flags.writeable)


class _Matrix:
    """A sparse sub-matrix: CSC structure and the gather of its values (``-1``: zero)."""

    def __init__(self, rows, cols, gather, shape) -> None:
        order, self.indices, self.indptr = _csc(rows, cols, shape)
        self.gather = gather[order]
        self.shape = shape
        # the transposed entry of each entry (or the zero slot), for the symmetry test
        m = shape[0]
        keys = cols[order].astype(np.int64) * m + rows[order]
        tkeys = rows[order].astype(np.int64) * m + cols[order]
        pos = np.searchsorted(keys, tkeys)
        pos = np.minimum(pos, max(keys.size - 1, 0))
        hit = keys[pos] == tkeys if keys.size else np.zeros(0, bool)
        self.transposed = np.where(hit, pos, -1)

    def values(self, src: np.ndarray) -> np.ndarray:
        """The values in CSC order, from the array the gather indexes."""
        return src[self.gather]

    def matrix(self, vals: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((vals, self.indices, self.indptr), shape=self.shape)

    def symmetric(self, vals: np.ndarray, tol: float = 1e-13) -> bool:
        """``|a - a^T| <= tol max|a|``."""
        if not vals.size:
            return True
        ext = np.append(vals, 0.0)
        return bool(np.abs(vals - ext[self.transposed]).max() <= tol * np.abs(vals).max())


class BlockPart:
    """One block's index maps: its matrix, harmonic form, and couplings to ``R``."""

    def __init__(self, spec, idx, e_in, lr_in, lc_in, e_pr, lr_pr, rc_pr, e_rp, rr_rp, lc_rp,
                 n_r: int, zero: int) -> None:
        self.spec, self.idx = spec, idx
        self.pair = isinstance(spec, tuple)
        self.nc = len(spec[0]) if self.pair else idx.size
        self.pr, self.rp = e_pr, e_rp
        # the maps are built when the block is first needed (blocks that never couple to
        # R, e.g. the pressures of unloaded symmetry classes, mostly are not)
        self._args = (e_in, lr_in, lc_in, lr_pr, rc_pr, rr_rp, lc_rp, n_r, zero)
        self._built = False

    def _build(self) -> None:
        if self._built:
            return
        e_in, lr_in, lc_in, lr_pr, rc_pr, rr_rp, lc_rp, n_r, zero = self._args
        e_rp, idx, nc = self.rp, self.idx, self.nc
        m = idx.size
        self._built = True
        self.whole = _Matrix(lr_in, lc_in, e_in, (m, m))
        # R columns that reach the block (structurally), and the dense right-hand side
        self.cols = np.unique(rc_pr)
        self.pr_pos = lr_pr.astype(np.int64) * self.cols.size + np.searchsorted(self.cols,
                                                                                 rc_pr)
        self.pr_col = np.searchsorted(self.cols, rc_pr)
        order, self.rb_indices, self.rb_indptr = _csr(rr_rp, lc_rp, (n_r, m))
        self.rp_sorted = e_rp[order]
        self.n_r = n_r
        if not self.pair:
            return
        # quadrants of the pair: A (c, c), B (c, s), C (s, c), D (s, s); harmonic form
        # D = A, C = -B, compared on the union of their patterns
        q = (lr_in >= nc) * 2 + (lc_in >= nc)
        r0, c0 = lr_in % nc, lc_in % nc
        keys = [r0[q == k].astype(np.int64) * nc + c0[q == k] for k in range(4)]
        ents = [e_in[q == k] for k in range(4)]
        union_ad, *self.ad = _aligned(keys[0], ents[0], keys[3], ents[3], zero)
        _, *self.bc = _aligned(keys[1], ents[1], keys[2], ents[2], zero)
        # A + iB on the union of the patterns of A and B
        union_ab, *self.ab = _aligned(keys[0], ents[0], keys[1], ents[1], zero)
        self.complex = _Matrix(union_ab // nc, union_ab % nc, np.arange(union_ab.size),
                               (nc, nc))
        self.real = _Matrix(union_ad // nc, union_ad % nc, np.arange(union_ad.size), (nc, nc))

    def classify(self, data: np.ndarray) -> dict:
        """The block for the elimination: kind ``real``, ``pair`` or ``pair-real``.

        ``data`` has a zero appended (the zero slot of the gathers). ``vals`` are the
        block's values on the sub-matrix map ``sym_of`` (:meth:`_Matrix.matrix` builds the
        matrix, :meth:`_Matrix.symmetric` tells whether it is symmetric; both are asked
        only when needed, :func:`block_matrix`).
        """
        self._build()
        if self.pair:
            a, d = data[self.ad[0]], data[self.ad[1]]
            b, c = data[self.bc[0]], data[self.bc[1]]
            scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), 1e-300)
            if np.abs(d - a).max(initial=0.0) <= 1e-13 * scale and \
                    np.abs(c + b).max(initial=0.0) <= 1e-13 * scale:
                if not np.any(b):
                    vals = self.real.values(a)
                    return dict(kind="pair-real", idx=self.idx, nc=self.nc, lu=None,
                                vals=vals, sym_of=self.real)
                vals = self.complex.values(data[self.ab[0]] + 1j * data[self.ab[1]])
                return dict(kind="pair", idx=self.idx, nc=self.nc, lu=None,
                            vals=vals, sym_of=self.complex)
        vals = self.whole.values(data)
        return dict(kind="real", idx=self.idx, lu=None, vals=vals, sym_of=self.whole)

    def couplings(self, data: np.ndarray):
        """``(nz, rhs, a_rb)``: R columns with nonzero coupling, ``A_PR[:, nz]``, ``A_RP``."""
        self._build()
        vals = data[self.pr]
        rhs = np.zeros((self.idx.size, self.cols.size))
        rhs.ravel()[self.pr_pos] = vals
        hit = np.bincount(self.pr_col, np.abs(vals), self.cols.size) > 0
        a_rb = sp.csr_matrix((data[self.rp_sorted], self.rb_indices, self.rb_indptr),
                             shape=(self.n_r, self.idx.size))
        return self.cols[hit], rhs[:, hit], a_rb


class SchurPattern:
    """The index maps of :class:`~contband._core.linalg.BlockSchur` for one CSR pattern.

    Parameters
    ----------
    a
        CSR matrix (its pattern; values only to validate it).
    blocks
        The block list (index arrays or ``(c, s)`` pairs).
    """

    _cache: dict = {}

    def __init__(self, a: sp.csr_matrix, blocks) -> None:
        n = a.shape[0]
        self.n = n
        indices = [np.concatenate(b) if isinstance(b, tuple) else np.asarray(b) for b in blocks]
        self.indices = indices
        bid = np.full(n, -1, dtype=np.int64)
        loc = np.zeros(n, dtype=np.int64)
        for i, idx in enumerate(indices):
            bid[idx] = i
            loc[idx] = np.arange(idx.size)
        self.r = r = np.flatnonzero(bid < 0)
        rpos = np.full(n, -1, dtype=np.int64)
        rpos[r] = np.arange(r.size)
        rows = np.repeat(np.arange(n), np.diff(a.indptr))
        cols = a.indices.astype(np.int64)
        br, bc = bid[rows], bid[cols]
        #: entries between two different blocks: they must hold zeros
        self.cross = np.flatnonzero((br >= 0) & (bc >= 0) & (br != bc))
        rr = np.flatnonzero((br < 0) & (bc < 0))
        self.rr, self.rr_flat = rr, rpos[rows[rr]] * r.size + rpos[cols[rr]]
        zero = a.nnz  # the zero slot appended to the values
        groups = []
        for mask, key in (((br >= 0) & (br == bc), br), ((br >= 0) & (bc < 0), br),
                          ((br < 0) & (bc >= 0), bc)):
            e = np.flatnonzero(mask)
            e = e[np.argsort(key[e], kind="stable")]
            cuts = np.searchsorted(key[e], np.arange(len(indices) + 1))
            groups.append([e[cuts[i]:cuts[i + 1]] for i in range(len(indices))])
        self.parts = []
        for i, (spec, idx) in enumerate(zip(blocks, indices)):
            e_in, e_pr, e_rp = (g[i] for g in groups)
            self.parts.append(BlockPart(
                spec, idx, e_in, loc[rows[e_in]], loc[cols[e_in]], e_pr, loc[rows[e_pr]],
                rpos[cols[e_pr]], e_rp, rpos[rows[e_rp]], loc[cols[e_rp]], r.size, zero))
        # the couplings of all the blocks to R in one gather (:meth:`coupled`)
        links = [np.concatenate([p.pr, p.rp]) for p in self.parts]
        self._links = np.concatenate(links).astype(np.int64) if links else np.zeros(0, int)
        self._link_owner = np.repeat(np.arange(len(links)), [x.size for x in links])
        self.key = (a.indptr.copy(), a.indices.copy())
        # read-only index arrays (those of a bordered pattern, shared by its matrices,
        # held here): the same memory again is the same pattern, without comparing it
        self.shared = (a.indptr, a.indices) if _shared(a) else None
        self.blocks = blocks  # held: its id keys the cache

    @classmethod
    def of(cls, a: sp.csr_matrix, blocks) -> SchurPattern:
        """The (cached) pattern of ``a`` with ``blocks``."""
        k = (a.shape[0], a.nnz, id(blocks))
        hit = cls._cache.get(k)
        if hit is not None and hit.blocks is blocks and hit.shared is not None and \
                _shared(a) and all(_address(x) == _address(y)
                                   for x, y in zip(hit.shared, (a.indptr, a.indices))):
            return hit
        if hit is None or hit.blocks is not blocks or not (np.array_equal(hit.key[0], a.indptr)
                               and np.array_equal(hit.key[1], a.indices)):
            if len(cls._cache) > 8:
                cls._cache.clear()
            hit = cls._cache[k] = cls(a, blocks)
        return hit

    def coupled(self, data: np.ndarray) -> np.ndarray:
        """Per block, whether a nonzero value couples it to ``R`` (else it can wait)."""
        hit = self._link_owner[data[self._links] != 0]
        return np.bincount(hit, minlength=len(self.parts)) > 0

    def rr_matrix(self, data: np.ndarray) -> np.ndarray:
        """Dense :math:`A_{RR}`."""
        m = self.r.size
        out = np.zeros(m * m)
        out[self.rr_flat] = data[self.rr]
        return out.reshape(m, m)


def block_matrix(b: dict) -> sp.csc_matrix:
    """The sparse matrix of a classified block (built once, when first needed)."""
    if "mat" not in b:
        b["mat"] = b["sym_of"].matrix(b["vals"])
    return b["mat"]
