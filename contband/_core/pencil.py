r"""Blocks :math:`K - sM` of a symmetric definite pencil, solved through its eigenvectors.

The pressures of a linear fluid give, in every harmonic :math:`k` of a harmonic-balance
Jacobian, the block :math:`H - (k\omega)^2 L`: the same two matrices at a different shift
at every harmonic and every frequency. With :math:`K\Phi = M\Phi\Lambda`,
:math:`\Phi^TM\Phi = I` (one dense generalized eigendecomposition, for a block of at most
:data:`PENCIL_MAX` unknowns),

.. math:: (K - sM)^{-1} = \Phi\,(\Lambda - sI)^{-1}\Phi^T,\qquad
          \operatorname{sign}\det(K - sM) = \prod_i \operatorname{sign}(\lambda_i - s),

so a block costs two products with :math:`\Phi` instead of a sparse LU, at any shift.
:class:`~contband._core.linalg.BlockSchur` uses it for a block whose values are those of
the pencil (checked to rounding, :meth:`SymmetricPencil.shift`). The solves in modal
coordinates are backward stable at every shift when the eigendecomposition is (its
eigenpairs' backward errors and :math:`\Phi^TM\Phi - I` are checked once, at rounding
level); every solve of the whole matrix is still checked and refined against it
(:meth:`~contband._core.linalg.BlockSchur.solve`), and falls back to a plain LU, as with
the LUs of the blocks, next to an acoustic resonance where the elimination loses accuracy.
"""

from __future__ import annotations

import hashlib
import logging
from collections import OrderedDict

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from contband._core.errors import SingularJacobianError

log = logging.getLogger("contband")

#: Largest block solved through the eigenvectors: the dense eigendecomposition costs about
#: 40 sparse LUs of a 3-D acoustic block at 676 unknowns (0.15 s) and grows as n^3.
PENCIL_MAX = 2000
#: A block is the pencil at shift ``s`` when ``|A - (K - sM)| <= PENCIL_MATCH max|A|``.
PENCIL_MATCH = 1e-13
#: The eigendecomposition is used when its backward error (:meth:`SymmetricPencil.eig`)
#: is at most this (measured 1.8e-15 .. 4.0e-15 on the band's pressures, mesh levels 0 and 1).
PENCIL_BACKWARD = 1e-12


class SymmetricPencil:
    r"""The pencil :math:`K - sM`, :math:`K` symmetric, :math:`M` symmetric positive definite.

    Parameters
    ----------
    k, m
        Square sparse (or dense) matrices of one size, in the block's local order.
    """

    #: eigendecompositions by content (pencils rebuilt for another harmonic count reuse them)
    _eig: OrderedDict = OrderedDict()

    def __init__(self, k, m) -> None:
        self.k = sp.csr_matrix(k)
        self.m = sp.csr_matrix(m)
        if self.k.shape != self.m.shape or self.k.shape[0] != self.k.shape[1]:
            raise ValueError("a pencil needs two square matrices of one size")
        self.size = self.k.shape[0]
        self._on = {}  # the pencil's values on a block's pattern, by pattern

    def _key(self) -> str:
        h = hashlib.sha1()
        for a in (self.k, self.m):
            a.sort_indices()
            for v in (a.data, a.indices, a.indptr):
                h.update(np.ascontiguousarray(v).tobytes())
        return h.hexdigest()

    def eig(self, compute: bool = True):
        """``(lam, phi)`` of :math:`K\\Phi = M\\Phi\\Lambda`, :math:`\\Phi^TM\\Phi = I`; None.

        None when the block is larger than :data:`PENCIL_MAX`, :math:`K` or :math:`M` is
        not symmetric, :math:`M` not positive definite or the eigendecomposition's backward
        error (:attr:`backward`) above :data:`PENCIL_BACKWARD` (the block is then
        factorized by a sparse LU). With ``compute=False`` only one computed before.
        """
        if self.size > PENCIL_MAX:
            return None
        if "_lam_phi" in self.__dict__:
            return self._lam_phi
        key = self._key()
        hit = SymmetricPencil._eig.get(key)
        if hit is None and not compute:
            return None
        if hit is None:
            hit = None, None, np.inf
            if _symmetric(self.k) and _symmetric(self.m):
                try:
                    lam, phi = sla.eigh(self.k.toarray(), self.m.toarray(),
                                        check_finite=False)
                    phi = np.ascontiguousarray(phi)
                    err = self._backward_error(lam, phi)
                    hit = (lam, phi, err) if err <= PENCIL_BACKWARD else (None, None, err)
                    if err > PENCIL_BACKWARD:
                        log.debug("pencil eigendecomposition inaccurate (%.1e): sparse LUs",
                                  err)
                except (np.linalg.LinAlgError, ValueError) as exc:
                    log.debug("pencil not definite (%s): sparse LUs", exc)
            SymmetricPencil._eig[key] = hit
            while len(SymmetricPencil._eig) > 8:
                SymmetricPencil._eig.popitem(last=False)
        #: the backward error of the eigendecomposition (inf if there is none)
        self.backward = hit[2]
        self._lam_phi = None if hit[0] is None else hit[:2]
        return self._lam_phi

    def _backward_error(self, lam: np.ndarray, phi: np.ndarray) -> float:
        """The eigendecomposition's error: eigenpair backward errors, M-orthonormality.

        :math:`\\max_j \\|K\\phi_j - \\lambda_jM\\phi_j\\| / ((\\|K\\| + |\\lambda_j|\\|M\\|)
        \\|\\phi_j\\|)` and :math:`\\max|\\Phi^TM\\Phi - I|`: when both are at rounding
        level the solves in modal coordinates are backward stable at every shift.
        """
        mphi = np.asarray(self.m @ phi)
        res = np.asarray(self.k @ phi) - mphi * lam[None, :]
        nk, nm = (float(sla.norm(a.toarray(), 1)) for a in (self.k, self.m))
        pair = np.linalg.norm(res, axis=0) / ((nk + np.abs(lam) * nm)
                                              * np.linalg.norm(phi, axis=0))
        gram = phi.T @ mphi
        gram[np.diag_indices_from(gram)] -= 1.0
        return max(float(pair.max(initial=0.0)), float(np.abs(gram).max()))

    def shift(self, vals: np.ndarray, pattern) -> float | None:
        """The shift ``s`` with the block = :math:`K - sM` to rounding, else None.

        ``vals`` are the block's values on ``pattern`` (a sub-matrix map with CSC
        ``indices``, ``indptr`` and ``shape``, fixed per pattern part: the pencil's values
        on it are gathered once).
        """
        on = self._on.get(id(pattern))
        if on is None or on[0] is not pattern:
            on = (pattern, *self._values_on(pattern))
            self._on[id(pattern)] = on
        _, kv, mv = on
        if kv is None:
            return None
        mm = float(mv @ mv)
        if mm == 0.0:
            return None
        s = -float((vals - kv) @ mv) / mm
        scale = np.abs(vals).max(initial=0.0)
        if np.abs(vals - kv + s * mv).max(initial=0.0) > PENCIL_MATCH * scale:
            return None
        return s

    def _values_on(self, pattern):
        """K's and M's values at the pattern's entries (None if they have entries outside)."""
        if tuple(pattern.shape) != self.k.shape:
            return None, None
        row = np.asarray(pattern.indices)
        col = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr))
        kv = np.asarray(self.k[row, col]).ravel()
        mv = np.asarray(self.m[row, col]).ravel()
        if not np.isclose(np.abs(kv).sum(), abs(self.k).sum(), rtol=1e-14, atol=0) or \
                not np.isclose(np.abs(mv).sum(), abs(self.m).sum(), rtol=1e-14, atol=0):
            return None, None
        return kv, mv


def _symmetric(a: sp.csr_matrix) -> bool:
    """``|a - a^T| <= PENCIL_MATCH max|a|`` (eigh reads one triangle only)."""
    d = abs(a - a.T)
    return not d.nnz or d.max() <= PENCIL_MATCH * abs(a).max()


class PencilSolver:
    r""":math:`(K - sM)^{-1}` at one shift, with a sparse LU's ``solve`` (and ``shape``).

    Right-hand sides are real or complex, one column or several; rows that are zero in
    every column (the couplings of a fluid reach a few pressures only) are skipped.
    """

    def __init__(self, lam: np.ndarray, phi: np.ndarray, s: float) -> None:
        self.phi = phi
        self.d = lam - s
        self.shape = phi.shape
        if np.any(self.d == 0.0):
            raise SingularJacobianError("the Jacobian is exactly singular")

    def solve(self, b: np.ndarray) -> np.ndarray:
        """:math:`x = \\Phi(\\Lambda - s)^{-1}\\Phi^Tb`."""
        b = np.asarray(b)
        b2 = b[:, None] if b.ndim == 1 else b
        if np.iscomplexobj(b2):
            # the real and imaginary parts as real columns: real products with Phi (a
            # complex product would copy Phi into a complex array first)
            k = b2.shape[1]
            x = self.solve(np.concatenate([b2.real, b2.imag], axis=1))
            x = x[:, :k] + 1j * x[:, k:]
            return x[:, 0] if b.ndim == 1 else x
        rows = np.flatnonzero(np.any(b2 != 0, axis=1))
        if rows.size < 0.5 * b2.shape[0]:
            y = self.phi[rows].T @ b2[rows]
        else:
            y = self.phi.T @ b2
        x = self.phi @ (y / self.d[:, None])
        return x[:, 0] if b.ndim == 1 else x

    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det(K - sM)` (:math:`\\det M > 0`)."""
        return -1 if np.count_nonzero(self.d < 0) % 2 else 1


class ModalBlocks:
    r"""The blocks of one block elimination that share a pencil, in its modal coordinates.

    A block's unknowns (both halves of a pair alike) are :math:`p = \Phi\eta`; in
    :math:`\eta` the block is the diagonal :math:`\Lambda - sI`, its coupling to the rest
    ``R`` is :math:`\Phi^TA_{PR}` (the couplings reach a few rows: cheap) and
    :math:`A_{RP}\Phi` (a few rows of ``R``). :math:`A_{PP}^{-1}A_{PR}` is kept as
    :math:`\eta` coefficients ``z``, never expanded; the expansions :math:`\Phi\eta` of a
    solve are one product with :math:`\Phi` for all the blocks together.
    """

    def __init__(self, phi: np.ndarray) -> None:
        self.phi = phi  # C order: scipy's sparse products with it copy an F-order array
        self.entries: list[dict] = []

    def _project(self, b: np.ndarray) -> np.ndarray:
        """:math:`\\Phi^Tb` for columns ``b`` (the zero rows skipped)."""
        rows = np.flatnonzero(np.any(b != 0, axis=1))
        if rows.size == 0:
            return np.zeros((self.phi.shape[1], b.shape[1]))
        if rows.size < 0.5 * b.shape[0]:
            return self.phi[rows].T @ b[rows]
        return self.phi.T @ b

    #: where each block's couplings sit, by pattern part (:meth:`_maps_of`)
    _maps: dict = {}
    #: the last full rows of A_RP and their product with Phi
    _rows: dict = {}

    @classmethod
    def _maps_of(cls, part, nc: int):
        """Index maps of a part's couplings (computed once per pattern part).

        :math:`A_{RP}`'s rows of ``R`` split into sparse ones (the structure reaches a few
        pressures) and full ones (the bordering row); :math:`A_{PR}`'s columns likewise
        (the frequency's column is full). The two kinds are multiplied by :math:`\\Phi`
        apart: the sparse ones on the few rows of :math:`\\Phi` they reach.
        """
        hit = cls._maps.get(id(part))
        if hit is not None and hit[0] is part:
            return hit[1]
        # A_RP: CSR rows of R, local columns
        row = np.repeat(np.arange(part.rb_indptr.size - 1), np.diff(part.rb_indptr))
        col = part.rb_indices.astype(np.int64)
        full = np.flatnonzero(np.bincount(row, minlength=part.rb_indptr.size - 1) > 0.5 * nc)
        on = np.isin(row, full)
        rr, rinv = np.unique(row[~on], return_inverse=True)
        uc, cinv = np.unique(col[~on] % nc, return_inverse=True)
        maps = dict(rr=np.concatenate([rr, full]), uc=uc, n_full=full.size,
                    sparse=((col[~on] // nc, rinv, cinv), part.rp_sorted[~on]),
                    full=((col[on] // nc, np.searchsorted(full, row[on]), col[on] % nc),
                          part.rp_sorted[on]))
        # A_PR: local rows, columns of R (part.cols)
        lr = part.pr_pos // max(part.cols.size, 1)
        pc = part.pr_col
        fc = np.flatnonzero(np.bincount(pc, minlength=part.cols.size) > 0.5 * nc)
        on = np.isin(pc, fc)
        sc, sinv = np.unique(pc[~on], return_inverse=True)
        pr_rows, prinv = np.unique(lr[~on] % nc, return_inverse=True)
        maps.update(nz=part.cols[np.concatenate([sc, fc])], pr_rows=pr_rows,
                    n_sc=sc.size, n_fc=fc.size,
                    pr_sparse=((lr[~on] // nc, prinv, sinv), part.pr[~on]),
                    pr_full=((lr[on] // nc, lr[on] % nc, np.searchsorted(fc, pc[on])),
                             part.pr[on]))
        if len(cls._maps) > 256:
            cls._maps.clear()
        cls._maps[id(part)] = (part, maps)
        return maps

    def add(self, blk: dict, d: np.ndarray, data: np.ndarray) -> np.ndarray:
        """A block to eliminate: its shifted eigenvalues ``d`` and the matrix values.

        Returns the columns of ``R`` its coupling :math:`A_{PR}` reaches.
        """
        nc = self.phi.shape[0]
        halves = 2 if blk["kind"] == "pair-real" else 1
        m = self._maps_of(blk["part"], nc)
        small = np.zeros((halves, m["rr"].size - m["n_full"], m["uc"].size))
        small[m["sparse"][0]] = data[m["sparse"][1]]
        dense = np.zeros((halves, m["n_full"], nc))
        dense[m["full"][0]] = data[m["full"][1]]
        pr_small = np.zeros((halves, m["pr_rows"].size, m["n_sc"]))
        pr_small[m["pr_sparse"][0]] = data[m["pr_sparse"][1]]
        pr_full = np.zeros((halves, nc, m["n_fc"]))
        pr_full[m["pr_full"][0]] = data[m["pr_full"][1]]
        self.entries.append(dict(blk=blk, d=d, rr=m["rr"], nz=m["nz"], halves=halves,
                                 aq=small @ self.phi[m["uc"]], dense=dense,
                                 pr_rows=m["pr_rows"], pr_small=pr_small, pr_full=pr_full))
        return m["nz"]

    def eliminate(self, schur: np.ndarray) -> None:
        """:math:`\\Sigma` ``-=`` :math:`A_{RP}A_{PP}^{-1}A_{PR}` of every block, in place."""
        nc = self.phi.shape[0]
        if not self.entries:
            return
        # the full rows and columns of all the blocks: one product with Phi each; the rows
        # (the bordering row: the tangent) are the same for all factorizations of a step
        rows = np.concatenate([e["dense"].reshape(-1, nc) for e in self.entries])
        kept = ModalBlocks._rows.get(id(self.phi))
        if kept is not None and kept[0] is self.phi and np.array_equal(kept[1], rows):
            rows_phi = kept[2]
        else:
            rows_phi = rows @ self.phi
            ModalBlocks._rows.clear()
            ModalBlocks._rows[id(self.phi)] = (self.phi, rows, rows_phi)
        cols_phi = self.phi.T @ np.concatenate(
            [e["pr_full"][h] for e in self.entries for h in range(e["halves"])], axis=1)
        at_rows = at_cols = 0
        for e in self.entries:
            h, nf = e["halves"], e["pr_full"].shape[2]
            sub = self.phi[e["pr_rows"]].T
            z = np.concatenate([sub @ e["pr_small"], cols_phi[:, at_cols:at_cols + h * nf]
                                .reshape(nc, h, nf).transpose(1, 0, 2)], axis=2)
            e["z"] = z / e["d"][None, :, None]
            at_cols += h * nf
            nd = e["dense"].shape[1] * h
            e["aq"] = np.concatenate([e["aq"], rows_phi[at_rows:at_rows + nd].reshape(
                h, -1, nc)], axis=1)
            at_rows += nd
            del e["dense"]
            schur[np.ix_(e["rr"], e["nz"])] -= np.matmul(e["aq"], e["z"]).sum(axis=0)

    def forward(self, b2: np.ndarray, rhs_r: np.ndarray) -> list[np.ndarray]:
        """The blocks' :math:`\\eta` of :math:`A_{PP}^{-1}b_P`; ``rhs_r -= A_{RP}y`` in place."""
        nc = self.phi.shape[0]
        k = b2.shape[1]
        parts = [b2[e["blk"]["idx"]] for e in self.entries]
        stacked = np.concatenate([p.reshape(e["halves"], nc, k).transpose(1, 0, 2)
                                  .reshape(nc, -1) for p, e in zip(parts, self.entries)],
                                 axis=1)
        eta = self._project(stacked)
        ys, col = [], 0
        for e in self.entries:
            w = e["halves"] * k
            y = eta[:, col:col + w].reshape(nc, e["halves"], k).transpose(1, 0, 2)
            y = y / e["d"][None, :, None]
            col += w
            rhs_r[e["rr"]] -= np.matmul(e["aq"], y).sum(axis=0)
            ys.append(y)
        return ys

    def back(self, ys: list[np.ndarray], xr: np.ndarray, x: np.ndarray) -> None:
        """``x[P] =`` :math:`\\Phi(\\eta_y - z\\,x_R)` for every block, in place."""
        nc = self.phi.shape[0]
        k = xr.shape[1]
        etas = [y - e["z"] @ xr[e["nz"]] for y, e in zip(ys, self.entries)]
        stacked = np.concatenate([eta.transpose(1, 0, 2).reshape(nc, -1) for eta in etas],
                                 axis=1)
        full = self.phi @ stacked
        col = 0
        for e in self.entries:
            w = e["halves"] * k
            x[e["blk"]["idx"]] = full[:, col:col + w].reshape(nc, e["halves"], k) \
                .transpose(1, 0, 2).reshape(-1, k)
            col += w
