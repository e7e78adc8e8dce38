"""Orderings of the harmonic-balance unknowns for the sparse factorization.

The DOFs follow the breadth-first levels of their coupling from a pseudo-peripheral DOF
(George and Liu), with all harmonics of a DOF together: the Jacobian is then block
tridiagonal on the levels. The linear DOFs of a system (a fluid's pressures) are instead
eliminated block by block, harmonic by harmonic.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contband._core.errors import ParameterError
from contband._core.pencil import SymmetricPencil


class FactorOrdering:
    """DOF coupling, factor order and elimination blocks of a harmonic-balance system.

    A mixin of :class:`~contband.discretizations.harmonic_balance.HarmonicBalance`: it
    reads the system's matrices and tangent pattern and caches what it computes.
    """

    def factor_blocks(self):
        """Index blocks of the system's linear DOFs per harmonic, for block elimination.

        For every group ``P`` of :meth:`System.linear_dofs`: ``P_0`` and the pairs
        ``(P_c1, P_s1), ..., (P_cH, P_sH)`` in the coefficient layout. None when the
        Jacobian is dense or the system has no linear DOFs. The nonlinear tangent must
        not touch them (checked).
        """
        if "_blocks" not in self.__dict__:
            groups = self._linear_groups()
            self._blocks = None
            if self.sparse and groups:
                every = np.concatenate(groups)
                if np.isin(self._pr, every).any() or np.isin(self._pc, every).any():
                    raise ParameterError("linear_dofs must not carry nonlinear forces")
                n = self.n_dof
                self._blocks = list(groups) + [
                    ((2 * k - 1) * n + g, 2 * k * n + g)
                    for k in range(1, self.n_harmonics + 1) for g in groups]
        return self._blocks

    def factor_pencils(self):
        r"""The pencil :math:`K_{PP} - sM_{PP}` of each block of :meth:`factor_blocks`, or None.

        A linear group ``P`` without damping has the block :math:`K_{PP} - (k\omega)^2M_{PP}`
        at every harmonic ``k`` (both halves of a pair): one pencil per group, solved
        through its eigenvectors at any shift (:mod:`contband._core.pencil`; a block whose
        values are not the pencil's, e.g. with a harmonic operator, keeps its LU).
        """
        blocks = self.factor_blocks()
        return None if blocks is None else self.group_pencils() * (self.n_harmonics + 1)

    def group_pencils(self) -> list:
        """:math:`(K_{PP}, M_{PP})` of each linear DOF group ``P`` (a ``SymmetricPencil``)."""
        if "_group_pencils" not in self.__dict__:
            m, k = sp.csr_matrix(self._m), sp.csr_matrix(self._k)
            self._group_pencils = [SymmetricPencil(k[g][:, g], m[g][:, g])
                                   for g in self._linear_groups()]
        return self._group_pencils

    def factor_order(self) -> np.ndarray | None:
        """DOF-major ordering of the coefficients for a sparse LU, or None.

        The harmonics of each DOF are kept together and the DOFs follow the breadth-first
        levels of their coupling (:meth:`factor_levels`): the Jacobian is then block
        tridiagonal on the levels and banded with bandwidth about ``(b + 1)(2H + 1)`` for a
        DOF bandwidth ``b`` (SuperLU keeps that band: 2-7 times faster than its COLAMD
        ordering on FE strings, studies/benchmarks/bench_solver.py). None for a dense
        Jacobian or when linear DOFs are eliminated block by block (:meth:`factor_blocks`).
        """
        if not self.sparse or self.factor_blocks() is not None:
            return None
        if "_factor_order" not in self.__dict__:
            dofs, per_level = _dof_levels(self.coupling())
            r = 2 * self.n_harmonics + 1
            self._factor_order = (np.arange(r)[None, :] * self.n_dof + dofs[:, None]).ravel()
            self._factor_levels = per_level * r
        return self._factor_order

    def factor_levels(self) -> np.ndarray | None:
        """Unknowns per level of :meth:`factor_order`, or None (with it).

        Level ``k`` holds all harmonics of the DOFs at coupling distance ``k`` from a
        pseudo-peripheral DOF (George and Liu), so the Jacobian couples each level only to
        the levels next to it: block tridiagonal, factorized level by level
        (:class:`~contband._core.banded.BlockTridiagonalLU`).
        """
        return None if self.factor_order() is None else self._factor_levels

    def coupling(self) -> sp.csr_matrix:
        """Boolean DOF coupling of the Jacobian.

        Nonzeros of M, C, K, the EPMC matrix and the nonlinear tangent pattern (and of
        the first harmonic operator, if any).
        """
        if "_coupling" not in self.__dict__:
            n = self.n_dof
            pat = sp.csr_matrix((np.ones(len(self._pr)), (self._pr, self._pc)), shape=(n, n))
            for a in (self._m, self._c, self._k, self._me):
                pat = pat + abs(sp.csr_matrix(a))
            if self.system.has_harmonic_operator:
                op = self.system.harmonic_operator(1, 1.0)
                if op is not None:
                    pat = pat + abs(sp.csr_matrix(op[0]))
            pat.data[:] = 1.0
            self._coupling = pat
        return self._coupling


def _dof_band_order(coupling: sp.csr_matrix) -> np.ndarray:
    """Reverse Cuthill-McKee ordering of the DOFs (bandwidth-reducing)."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    return np.asarray(reverse_cuthill_mckee(sp.csr_matrix(coupling), symmetric_mode=False))


def _dof_levels(coupling: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """DOFs sorted by breadth-first level of their (symmetrized) coupling, and DOFs per level.

    Each connected component from a pseudo-peripheral DOF (George and Liu: restart from a
    least-connected DOF of the last level while the depth grows), so the levels are many
    and narrow; components follow one another (they are not coupled at all).
    """
    from scipy.sparse.csgraph import connected_components, shortest_path

    g = sp.csr_matrix(coupling, dtype=float)
    g = (g + g.T).tocsr()
    g.data[:] = 1.0
    degree = np.diff(g.indptr)
    _, labels = connected_components(g, directed=False)
    order, sizes = [], []
    for comp in np.unique(labels):
        nodes = np.flatnonzero(labels == comp)
        start = nodes[np.argmin(degree[nodes])]
        depth = shortest_path(g, unweighted=True, indices=start)[nodes]
        for _ in range(8):
            far = nodes[depth == depth.max()]
            cand = far[np.argmin(degree[far])]
            d2 = shortest_path(g, unweighted=True, indices=cand)[nodes]
            if d2.max() <= depth.max():
                break
            depth = d2
        level = _balanced(g, nodes, depth.astype(np.int64))
        order.append(nodes[np.argsort(level, kind="stable")])
        sizes.append(np.bincount(level))
    return np.concatenate(order), np.concatenate(sizes)


def _balanced(g: sp.csr_matrix, nodes: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Breadth-first levels evened out (they stay block tridiagonal).

    A DOF of level k + 1 without a neighbour in level k + 2 moves to level k while level
    k is the smaller. From a single peripheral DOF the first level is that DOF and the
    second its node's other DOFs with the next node's (the string: 1 and 3 DOFs, then 2
    per node): evened out, every level is a node.
    """
    lev = np.full(g.shape[0], -1, dtype=np.int64)
    lev[nodes] = level
    counts = np.bincount(level)
    for k in range(counts.size - 1):
        if counts[k] >= counts[k + 1]:
            continue
        for d in nodes[level == k + 1]:
            nb = g.indices[g.indptr[d]:g.indptr[d + 1]]
            if counts[k] < counts[k + 1] - 1 and not np.any(lev[nb] == k + 2):
                lev[d] = k
                counts[k] += 1
                counts[k + 1] -= 1
        level = lev[nodes]
    return lev[nodes]


def _dof_bandwidth(coupling: sp.csr_matrix, order: np.ndarray) -> int:
    """Bandwidth of the DOF coupling in ``order``."""
    inv = np.empty_like(order)
    inv[order] = np.arange(order.size)
    c = sp.coo_matrix(coupling)
    return int(np.max(np.abs(inv[c.row] - inv[c.col]), initial=0))
