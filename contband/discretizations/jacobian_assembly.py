"""The harmonic-balance Jacobian: Galerkin blocks of the AFT tangent, dense or sparse.

The exact chain rule of the residual of :mod:`contband.discretizations.harmonic_balance`
through the AFT ([KL09] Eqs. 12--13): the tangent :math:`\\partial f_{nl}/\\partial q(\\tau)`
sampled at the AFT's phases gives Fourier coefficients :math:`\\hat c_m`, and the
projection of :math:`T(\\tau)\\,\\delta q(\\tau)` couples harmonics ``k`` and ``l``
through :math:`\\hat c_{|k-l|}` and :math:`\\hat c_{k+l}` (product-to-sum tables built
once). The linear blocks :math:`K - (k\\omega)^2 M` and :math:`\\pm k\\omega(C - \\xi M)`,
the harmonic operators :math:`Z_k(\\omega)` and the velocity tangent are added on the same
layout; a sparse Jacobian lives on a fixed pattern planned once.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contband._core import scope
from contband.discretizations import _fft


class JacobianAssembly:
    """Jacobian assembly of :class:`~contband.discretizations.harmonic_balance.HarmonicBalance`.

    A mixin: it reads the discretization's matrices (``_m``, ``_c``, ``_k``, ``_me``),
    tangent pattern (``_pr``, ``_pc``) and transforms (``_dft``, ``_to_time``,
    ``_to_frequency``), and writes the tables it builds on it.
    """

    def _build_jacobian_tables(self) -> None:
        """The product-to-sum tables of :func:`jacobian_tables` for this H, DOFs and pattern.

        They depend on nothing else, so a run builds them once for every discretization
        of the same layout (a parameter continuation makes one per parameter value).
        """
        h, n, pr, pc = self.n_harmonics, self.n_dof, self._pr, self._pc
        key = ("jacobian tables", h, n, pr.dtype.str, pr.tobytes(), pc.dtype.str,
               pc.tobytes())
        self.__dict__.update(scope.cached(key, lambda: jacobian_tables(h, n, pr, pc)))

    def _tangent_coefficients(self, samples: np.ndarray) -> np.ndarray:
        """Stacked ``[Re c; Im c]`` of the tangent's Fourier coefficients 0..2H."""
        dft = self._dft()
        if dft is not None:
            return dft[2] @ samples
        c = _fft.rfft(samples)[: 2 * self.n_harmonics + 1] / self.n_time
        return np.concatenate([c.real, c.imag])

    def _harmonic_jacobian(self, samples: np.ndarray) -> np.ndarray:
        """Galerkin blocks of a time-varying tangent, shape ``(2H + 1, 2H + 1, nnz)``."""
        c2 = self._tangent_coefficients(samples)
        return self._w1 * c2[self._idx1] + self._w2 * c2[self._idx2]

    @staticmethod
    def _coded_values(c2: np.ndarray) -> np.ndarray:
        """``[c2, -c2, 2 c2, -2 c2, 0]`` flattened: what the weight-coded gathers index."""
        ext = np.empty((5,) + c2.shape)
        ext[0] = c2
        np.negative(c2, out=ext[1])
        np.multiply(c2, 2.0, out=ext[2])
        np.multiply(c2, -2.0, out=ext[3])
        ext[4] = 0.0
        return ext.reshape(-1)

    def _tangent_values(self, samples: np.ndarray) -> np.ndarray:
        """Values of the Galerkin blocks of ``samples`` at the dense positions ``_flat``."""
        flat = self._coded_values(self._tangent_coefficients(samples))
        vals = np.take(flat, self._gc1)
        vals += np.take(flat, self._gc2)
        return vals

    def _dense_tangent_jacobian(self, samples: np.ndarray, omega: float, xi: float):
        """Dense Jacobian: the nonlinear blocks written once, then the linear blocks added.

        Writing the values into a zero matrix (no read of the positions) and adding the
        :math:`1 + 4H` linear blocks afterwards halves the memory traffic of the dense
        path (studies/benchmarks/README.md, "Residual and Jacobian at H = 32").
        """
        r, n = 2 * self.n_harmonics + 1, self.n_dof
        jac = np.zeros((r * n) ** 2)
        jac[self._flat] = self._tangent_values(samples)
        j4 = jac.reshape(r, n, r, n)
        j4[self._lin_rows, :, self._lin_cols, :] += self._linear_blocks(omega, xi)
        return jac.reshape(r * n, r * n)

    def _add_velocity_tangent(self, jac, dfdq, dfdqd, Xd, omega, drdw):
        """Nonlinear Jacobian blocks in general form (velocity dependence, sparse output)."""
        blocks = self._harmonic_jacobian(dfdq)
        if dfdqd is not None:
            bv = self._harmonic_jacobian(dfdqd)
            # chain rule through qd = omega * D x: columns a_l <- -l b_l, b_l <- l a_l
            bvd = np.zeros_like(bv)
            ll = np.arange(1, self.n_harmonics + 1)[None, :, None]
            bvd[:, 1::2] = -ll * bv[:, 2::2]
            bvd[:, 2::2] = ll * bv[:, 1::2]
            blocks = blocks + omega * bvd
            prod = dfdqd * self._to_time(Xd)[:, self._pc]
            drdw += self._to_frequency(self._scatter_rows(prod))
        return self._add_pattern_blocks(jac, blocks)

    def _scatter_rows(self, prod: np.ndarray) -> np.ndarray:
        """Sum pattern contributions ``prod`` (n_time, nnz) into their rows (n_time, n_dof)."""
        out = np.zeros((prod.shape[0], self.n_dof))
        np.add.at(out.T, self._pr, prod.T)
        return out

    def _sparse_plan(self):
        r"""Fixed sparsity of the sparse Jacobian and every term's data on it (built once).

        The union pattern of :math:`D^2\otimes M`, :math:`D\otimes C`, :math:`D\otimes M_e`,
        :math:`I\otimes K`, the nonlinear tangent blocks and the static diagonal. Each
        Jacobian is then one vector combination of the terms' data plus a ``bincount``
        of the nonlinear blocks, with no sparse additions or format conversions.
        """
        if "_plan" in self.__dict__:
            return self._plan
        n, r = self.n_dof, 2 * self.n_harmonics + 1
        size = n * r
        terms = [sp.kron(sp.csr_matrix(self._d2), sp.csr_matrix(self._m)).tocoo(),
                 sp.kron(sp.csr_matrix(self._d), sp.csr_matrix(self._c)).tocoo(),
                 sp.kron(sp.csr_matrix(self._d), sp.csr_matrix(self._me)).tocoo(),
                 sp.kron(sp.identity(r), sp.csr_matrix(self._k)).tocoo()]
        rr = np.arange(r)[:, None, None] * n + self._pr[None, None, :]
        cc = np.arange(r)[None, :, None] * n + self._pc[None, None, :]
        rr, cc = (a.ravel() for a in np.broadcast_arrays(rr, cc))
        diag = np.arange(size)
        keys = [t.row.astype(np.int64) * size + t.col for t in terms]
        keys += [rr.astype(np.int64) * size + cc, diag * size + diag]
        pattern, inv = _union(keys)
        nnz = pattern.size
        data = [np.bincount(i, t.data, nnz) for i, t in zip(inv[:4], terms)]
        rows = pattern // size
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=size))])
        indptr, indices = indptr.astype(np.int32), (pattern % size).astype(np.int32)
        for a in (indptr, indices):
            a.flags.writeable = False  # shared by the matrices built on it
        # the fast path: the nonlinear values in pattern order by weight-coded gathers (as
        # the dense _gc1/_gc2, here unsorted: the (r, s, p) order of the blocks), and the
        # linear terms only where they are nonzero
        nl = inv[4]
        by_pos = np.argsort(nl, kind="stable")
        unsorted = np.argsort(self._order, kind="stable")  # back to the (r, s, p) order
        codes = [g[unsorted][by_pos] for g in (self._gc1, self._gc2)]
        lin = np.flatnonzero(np.any([d != 0 for d in data], axis=0))
        # the damping terms' nonzeros (a linear fluid without radiation has none)
        damp = [np.flatnonzero(d) for d in data[1:3]]
        self._plan = dict(pattern=pattern, indices=indices, indptr=indptr, data=data,
                          damp=[(i, d[i]) for i, d in zip(damp, data[1:3])],
                          nl=nl, size=size, nl_pos=nl[by_pos], nl_codes=codes,
                          nl_covers=bool(nl.size == nnz), lin=lin,
                          lin_data=[d[lin] for d in data])
        return self._plan

    def _sparse_tangent_jacobian(self, samples: np.ndarray, omega: float, xi: float):
        """Sparse Jacobian on the plan, without full-length combinations or a bincount.

        The nonlinear values by two gathers, then the linear terms at their own (few)
        positions.
        """
        plan = self._sparse_plan()
        flat = self._coded_values(self._tangent_coefficients(samples))
        g1, g2 = plan["nl_codes"]
        vals = np.take(flat, g1)
        vals += np.take(flat, g2)
        if plan["nl_covers"]:
            data = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 - xi * a1x) + a0
        elif 2 * plan["lin"].size > plan["pattern"].size:
            # mostly linear entries (a linear fluid): the full-length combination, then
            # the nonlinear values where they are
            a2, _, _, a0 = plan["data"]
            data = omega**2 * a2
            data += a0
            (i1, v1), (i1x, v1x) = plan["damp"]  # the damping where it is nonzero
            data[i1] += omega * v1
            if xi != 0.0:
                data[i1x] -= (omega * xi) * v1x
            data[plan["nl_pos"]] += vals
        else:
            data = np.zeros(plan["pattern"].size)
            data[plan["nl_pos"]] = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 - xi * a1x) + a0
        return self._on_pattern(data)

    def _on_plan(self, jac) -> bool:
        """Whether ``jac`` is a matrix on the fixed pattern (entries can be added in place)."""
        plan = self.__dict__.get("_plan")
        return (plan is not None and isinstance(jac, sp.csr_matrix)
                and jac.indptr is plan["indptr"])

    def _on_pattern(self, data: np.ndarray) -> sp.csr_matrix:
        plan = self._plan
        return sp.csr_matrix((data, plan["indices"], plan["indptr"]),
                             shape=(plan["size"], plan["size"]))

    def _linear_jacobian(self, omega: float, xi: float):
        r = 2 * self.n_harmonics + 1
        if self.sparse:
            plan = self._sparse_plan()
            a2, a1, a1x, a0 = plan["data"]
            return self._on_pattern(omega**2 * a2 + omega * (a1 - xi * a1x) + a0)
        n = self.n_dof
        jac = np.zeros((r, n, r, n))
        jac[self._lin_rows, :, self._lin_cols, :] = self._linear_blocks(omega, xi)
        return jac.reshape(r * n, r * n)

    def _linear_blocks(self, omega: float, xi: float) -> np.ndarray:
        """The dense blocks of the linear part at ``(_lin_rows, _lin_cols)``."""
        M, C, K, Me = self._m, self._c, self._k, self._me
        k = np.arange(1, self.n_harmonics + 1)[:, None, None]
        dyn = K[None] - (k * omega) ** 2 * M[None]
        gyr = k * omega * (C - xi * Me)[None]
        return np.concatenate([K[None], dyn, dyn, gyr, -gyr])

    def _add_pattern_blocks(self, jac, blocks: np.ndarray):
        """Add nonlinear blocks ``(r, s, nnz)`` on the tangent pattern to the Jacobian."""
        n, r = self.n_dof, 2 * self.n_harmonics + 1
        if self._on_plan(jac):
            jac.data += np.bincount(self._plan["nl"], blocks.ravel(), jac.data.size)
            return jac
        if sp.issparse(jac):
            rr = (np.arange(r)[:, None, None] * n + self._pr[None, None, :])
            cc = (np.arange(r)[None, :, None] * n + self._pc[None, None, :])
            rr, cc = np.broadcast_arrays(rr, cc)
            nl = sp.coo_matrix((blocks.ravel(), (rr.ravel(), cc.ravel())),
                               shape=(n * r, n * r))
            return (jac + nl).tocoo()
        jac.reshape(-1)[self._flat] += blocks.ravel()[self._order]
        return jac

    def _add_ops_jacobian(self, jac, zs):
        """Real blocks ``[[Re Z, Im Z], [-Im Z, Re Z]]`` of every harmonic operator."""
        n, r = self.n_dof, 2 * self.n_harmonics + 1
        blocks = []
        if zs[0] is not None:
            blocks.append((0, 0, _real(zs[0])))
        for k in range(1, self.n_harmonics + 1):
            if zs[k] is None:
                continue
            a, b = _real(zs[k]), _imag(zs[k])
            blocks += [(2 * k - 1, 2 * k - 1, a), (2 * k - 1, 2 * k, b),
                       (2 * k, 2 * k - 1, -b), (2 * k, 2 * k, a)]
        if sp.issparse(jac):
            parts = []
            for i, j, blk in blocks:
                c = sp.coo_matrix(blk)
                parts.append((c.data, c.row + i * n, c.col + j * n))
            if not parts:
                return jac
            data, rows, cols = (np.concatenate(v) for v in zip(*parts))
            if self._on_plan(jac):
                plan = self._plan
                # entries inside the fixed pattern are added in place
                keys = rows.astype(np.int64) * plan["size"] + cols
                pos = np.minimum(np.searchsorted(plan["pattern"], keys), plan["pattern"].size - 1)
                if np.all(plan["pattern"][pos] == keys):
                    if 16 * data.size < jac.data.size:  # a few entries (a pressure gauge)
                        np.add.at(jac.data, pos, data)
                    else:
                        jac.data += np.bincount(pos, data, jac.data.size)
                    return jac
            return (jac + sp.coo_matrix((data, (rows, cols)), shape=(r * n, r * n))).tocoo()
        j4 = jac.reshape(r, n, r, n)
        for i, j, blk in blocks:
            j4[i, :, j, :] += blk.toarray() if sp.issparse(blk) else blk
        return jac


def _union(keys: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """``np.unique(np.concatenate(keys), return_inverse=True)``, the inverse split per part.

    One sort of the keys and a binary search per part (in sorted order: the parts of a
    Kronecker product mostly are), about four times faster than ``np.unique``'s argsort
    of millions of keys, with the same result.
    """
    s = np.sort(np.concatenate(keys))
    new = np.ones(s.size, dtype=bool)
    np.not_equal(s[1:], s[:-1], out=new[1:])
    pattern = s[new]
    inv = []
    for k in keys:
        if k.size < 2 or bool(np.all(k[1:] >= k[:-1])):
            inv.append(np.searchsorted(pattern, k))
            continue
        order = np.argsort(k)
        i = np.empty(k.size, dtype=np.intp)
        i[order] = np.searchsorted(pattern, k[order])
        inv.append(i)
    return pattern, inv


def _real(a):
    return a.real if sp.issparse(a) else np.real(a)


def _imag(a):
    return a.imag if sp.issparse(a) else np.imag(a)


def jacobian_tables(n_harmonics: int, n: int, pr: np.ndarray, pc: np.ndarray) -> dict:
    """Index and weight tables mapping tangent Fourier coefficients to Jacobian blocks.

    With :math:`\\hat c_m` the complex coefficients of a tangent :math:`T(\\tau)`,
    the Galerkin projection of :math:`T(\\tau)\\,\\delta q(\\tau)` couples harmonic rows
    ``r`` and columns ``s`` through :math:`\\hat c_{|k-l|}` and :math:`\\hat c_{k+l}`
    (product-to-sum formulas). Each entry is
    ``a1 Re c[m1] + b1 Im c[m1] + a2 Re c[m2] + b2 Im c[m2]``.

    ``pr``, ``pc``: the rows and columns of the ``n``-DOF tangent pattern. Returns the
    attributes of :class:`JacobianAssembly` (``_idx1``, ``_w1``, ``_gc1``, ``_flat``, ...),
    read-only: discretizations of the same layout share them.
    """
    t: dict = {}
    h = n_harmonics
    r = 2 * h + 1
    kind = np.zeros(r, dtype=int)  # 0: a0, 1: cos, 2: sin
    kind[1::2], kind[2::2] = 1, 2
    kk = np.concatenate([[0], np.repeat(np.arange(1, h + 1), 2)])
    K, L = np.meshgrid(kk, kk, indexing="ij")
    RK, SK = np.meshgrid(kind, kind, indexing="ij")
    sgn = np.sign(K - L)
    m1, m2 = np.abs(K - L), K + L
    a1, b1, a2, b2 = (np.zeros((r, r)) for _ in range(4))
    # row a0
    a1[(RK == 0) & (SK == 0)] = 1.0
    a1[(RK == 0) & (SK == 1)] = 1.0
    b1[(RK == 0) & (SK == 2)] = -1.0
    # column a0
    a1[(RK == 1) & (SK == 0)] = 2.0
    b1[(RK == 2) & (SK == 0)] = -2.0
    # cos/sin rows and columns
    cc, cs = (RK == 1) & (SK == 1), (RK == 1) & (SK == 2)
    sc, ss = (RK == 2) & (SK == 1), (RK == 2) & (SK == 2)
    a1[cc], a2[cc] = 1.0, 1.0
    b1[cs], b2[cs] = sgn[cs], -1.0
    b1[sc], b2[sc] = -sgn[sc], -1.0
    a1[ss], a2[ss] = 1.0, -1.0
    m1[RK == 0] = L[RK == 0]
    m1[SK == 0] = K[SK == 0]
    m2[(RK == 0) | (SK == 0)] = 0
    # every entry uses either Re or Im of each of c[m1], c[m2]: two gathers from the
    # stacked array [Re c; Im c] (rows 0..2H real parts, 2H+1..4H+1 imaginary parts)
    off = r
    use_im1, use_im2 = b1 != 0, b2 != 0
    t["_idx1"] = np.where(use_im1, m1 + off, m1)
    t["_idx2"] = np.where(use_im2, m2 + off, m2)
    t["_w1"] = np.where(use_im1, b1, a1)[..., None]
    t["_w2"] = np.where(use_im2, b2, a2)[..., None]
    # flat positions of the pattern blocks (r, s, p) in the dense Jacobian, and the
    # same gathers per Jacobian entry sorted by position: the dense Jacobian is then
    # written in memory order from a cache-resident coefficient array
    nnz = len(pr)
    rows = np.arange(r)[:, None, None] * n + pr[None, None, :]
    cols = np.arange(r)[None, :, None] * n + pc[None, None, :]
    flat = (rows * (r * n) + cols).ravel()
    order = np.argsort(flat, kind="stable")
    t["_flat"], t["_order"] = flat[order], order
    # the weights are 0, +-1 or +-2: fold them into the gather as rows of the stacked
    # [c, -c, 2c, -2c, 0] (no weight arrays, no multiplications; int32 indices)
    slot = {1.0: 0, -1.0: 1, 2.0: 2, -2.0: 3, 0.0: 4}
    rows2 = 2 * r  # rows of [Re c; Im c]
    for name, idx, w in (("_gc1", t["_idx1"], t["_w1"][..., 0]),
                         ("_gc2", t["_idx2"], t["_w2"][..., 0])):
        code = np.vectorize(slot.__getitem__, otypes=[np.int64])(w)
        g = ((code * rows2 + idx)[..., None] * nnz + np.arange(nnz)).ravel()[order]
        t[name] = (g.astype(np.int32 if g.max(initial=0) < 2**31 else np.int64))
    t["_flat"] = t["_flat"].astype(np.int32 if (r * n) ** 2 < 2**31 else np.int64)
    # harmonic blocks of the linear part: (row, col, kind) with kind 0: K - (k w)^2 M,
    # 1: +k w (C - xi M), 2: -k w (C - xi M)
    k = np.arange(1, h + 1)
    t["_lin_rows"] = np.concatenate([[0], 2 * k - 1, 2 * k, 2 * k - 1, 2 * k])
    t["_lin_cols"] = np.concatenate([[0], 2 * k - 1, 2 * k, 2 * k, 2 * k - 1])
    for a in t.values():
        a.flags.writeable = False
    return t
