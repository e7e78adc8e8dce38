r"""Certified reduced basis for the exact condensation of the fluid ([KL09] §3.1).

The decomposed formulation needs, per harmonic :math:`k` and frequency :math:`\omega`
(:math:`s = k\omega`), the fluid response to the band's motion

.. math:: Y(s) = \hat Z(s)^{-1} S, \qquad \hat Z(s) = H - s^2 L + isD,

only through :math:`G(s) = S^TY` and :math:`dG/ds`. One sparse LU per ``s`` costs
about 60 ms at 2870 fluid DOFs, and a branch needs thousands of ``s`` values. But
:math:`Y(s)` for all ``s`` of a branch lies in a low-dimensional subspace: the span of
the responses at a few frequencies (about 100–200 vectors on the paper's mesh
for 16 harmonics, against 11 columns of :math:`S` per ``s``).

:class:`CondensationBasis` keeps a real orthonormal basis :math:`V` of such responses
and the projected matrices :math:`V^THV, V^TLV, V^TDV, V^TS`. For a new ``s`` it solves
the Galerkin problem :math:`(V^T\hat Z V)\,y = V^TS` and estimates the relative residual
:math:`\|S - \hat Z V y\| / \|S\|` from a random sketch :math:`\Omega` of
``n_sketch`` rows (precomputed :math:`\Omega HV, \Omega LV, \Omega DV`; the estimate is within
a factor of about 2 with overwhelming probability, Balabanov & Nouy 2019). Above
``tol`` the exact response at ``s`` is computed by sparse LU, returned, and added to
the basis. So every returned :math:`G` has a residual below ``tol``: with a
complex-symmetric :math:`\hat Z` the error of the Galerkin :math:`G` is
:math:`R^T\hat Z^{-1}R`, quadratic in the residual (about 1e-16 relative for ``tol`` = 1e-8).

The basis is real (real and imaginary parts of the responses), so the projected
matrices stay real symmetric and :math:`V^T\hat ZV` complex symmetric like :math:`\hat Z`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from contband._core.linalg import solve_symmetric

# new directions below this (relative to the column norm) are round-off; keeping them
# costs little and avoids stalling at a residual floor of the truncated basis
_KEEP = 1e-13


class CondensationBasis:
    """Reduced basis for :math:`S^T(H - s^2L + isD)^{-1}S` with a residual guarantee.

    Parameters
    ----------
    H, L, D
        Fluid stiffness, mass and radiation matrices (``n_f`` square): sparse (the FE
        fluid, sparse LU to enrich) or dense (e.g. modal coordinates, dense LU).
    S
        Dense coupling columns (``n_f`` by ``n_c``), the band DOFs that load the air.
    tol
        Bound on the estimated relative residual of every returned response.
    n_sketch
        Rows of the Gaussian sketch that estimates the residual norm.
    """

    def __init__(self, H, L, D, S: np.ndarray, tol: float = 1e-8, n_sketch: int = 40,
                 seed: int = 0) -> None:
        self.sparse = all(sp.issparse(a) for a in (H, L, D))
        if self.sparse:
            self.H, self.L, self.D = H.tocsr(), L.tocsr(), D.tocsr()
        else:
            self.H, self.L, self.D = (a.toarray() if sp.issparse(a) else np.asarray(a, float)
                                      for a in (H, L, D))
        self.S = np.asarray(S, dtype=float)
        self.tol = float(tol)
        self.radiating = bool(abs(self.D).max() > 0) if self.D.size else False
        rng = np.random.default_rng(seed)
        n = self.S.shape[0]
        self._omega = rng.standard_normal((n_sketch, n)) / np.sqrt(n_sketch)
        self._omega_s = self._omega @ self.S
        self._norm_s = float(np.linalg.norm(self.S))
        self.V = np.zeros((n, 0))
        self._proj = {k: np.zeros((0, 0)) for k in "HLD"}
        self._sketch = {k: np.zeros((n_sketch, 0)) for k in "HLD"}
        self._vs = np.zeros((0, self.S.shape[1]))
        #: sparse LUs done (enrichments); :attr:`n_solves` counts all calls
        self.n_factorizations = 0
        self.n_solves = 0

    @property
    def size(self) -> int:
        """Number of basis vectors."""
        return self.V.shape[1]

    def _matrix(self, s: float):
        return self.H - (s * s) * self.L + (1j * s) * self.D

    def _enrich(self, y: np.ndarray) -> None:
        """Append the new directions of ``y`` (real and imaginary parts) to :math:`V`."""
        w = np.hstack([y.real, y.imag]) if self.radiating else y.real
        w = w / np.maximum(np.linalg.norm(w, axis=0), 1e-300)
        for _ in range(2):  # Gram-Schmidt twice: orthogonal to working precision
            w = w - self.V @ (self.V.T @ w)
        q, r = np.linalg.qr(w)
        keep = np.abs(np.diag(r)) > _KEEP
        q = q[:, keep]
        q = q - self.V @ (self.V.T @ q)
        q, _ = np.linalg.qr(q)
        if not q.shape[1]:
            return
        # grow the projected and sketched matrices by the new rows and columns only
        for key, mat in (("H", self.H), ("L", self.L), ("D", self.D)):
            mq = mat @ q
            old = self._proj[key]
            cross = self.V.T @ mq
            self._proj[key] = np.block([[old, cross], [cross.T, q.T @ mq]])
            self._sketch[key] = np.hstack([self._sketch[key], self._omega @ mq])
        self._vs = np.vstack([self._vs, q.T @ self.S])
        self.V = np.hstack([self.V, q])

    def _reduced(self, s: float):
        p = self._proj
        a = p["H"] - (s * s) * p["L"] + (1j * s) * p["D"]
        try:
            y = np.linalg.solve(a, self._vs.astype(complex))
        except np.linalg.LinAlgError:
            return None, np.inf
        sk = self._sketch
        r = self._omega_s - (sk["H"] @ y - (s * s) * (sk["L"] @ y) + (1j * s) * (sk["D"] @ y))
        return y, float(np.linalg.norm(r)) / self._norm_s

    def _poles(self):
        """Pole-residue form of the reduced model, rebuilt when the basis grows (or None).

        Without radiation, :math:`V^THV x = \\theta V^TLV x` (``eigh``); with it, the
        quadratic pencil :math:`\\hat Z_r(\\mu) = H_r + \\mu D_r + \\mu^2 L_r`,
        :math:`\\mu = is`, linearised to a companion matrix of size :math:`2m`. Then every
        ``s`` costs only divisions and products with ``n_c`` columns; the sketched residual
        still certifies the result (an ill-conditioned eigenbasis is not used).
        """
        if self.__dict__.get("_poles_size") == self.size:
            return self._pole_data
        self._poles_size, self._pole_data = self.size, None
        p, sk = self._proj, self._sketch
        m = self.size
        try:
            if not self.radiating:
                theta, x = sla.eigh(p["H"], p["L"])
                xs = x.T @ self._vs
                self._pole_data = ("real", theta, xs, sk["H"] @ x, sk["L"] @ x)
                return self._pole_data
            lr_inv_h = np.linalg.solve(p["L"], p["H"])
            lr_inv_d = np.linalg.solve(p["L"], p["D"])
            comp = np.block([[np.zeros((m, m)), np.eye(m)], [-lr_inv_h, -lr_inv_d]])
            lam, w = np.linalg.eig(comp)
            if np.linalg.cond(w) > 1e8:
                return None
            rhs = np.vstack([np.zeros_like(self._vs), np.linalg.solve(p["L"], self._vs)])
            qb = np.linalg.solve(w, rhs.astype(complex))
            top = w[:m]
            self._pole_data = ("complex", lam, qb, self._vs.T @ top,
                               sk["H"] @ top, sk["L"] @ top, sk["D"] @ top)
        except (np.linalg.LinAlgError, ValueError):
            self._pole_data = None
        return self._pole_data

    def _fast(self, s: float):
        """``(G, dG/ds, estimated relative residual)`` from the pole-residue form."""
        data = self._poles()
        if data is None:
            return None
        if data[0] == "real":
            _, theta, xs, sh, sl = data
            d = 1.0 / (theta - s * s)
            z = xs * d[:, None]
            g = xs.T @ z
            dg = xs.T @ (xs * (2.0 * s * d * d)[:, None])
            r = self._omega_s - (sh @ z - (s * s) * (sl @ z))
        else:
            _, lam, qb, rv, sh, sl, sd = data
            d = 1.0 / (1j * s - lam)
            z = qb * d[:, None]
            g = rv @ z
            dg = -1j * (rv @ (qb * (d * d)[:, None]))
            r = self._omega_s - (sh @ z - (s * s) * (sl @ z) + (1j * s) * (sd @ z))
        return g, dg, float(np.linalg.norm(r)) / self._norm_s

    def condensed(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """:math:`G(s) = S^T\\hat Z(s)^{-1}S` and :math:`dG/ds`, residual below ``tol``."""
        self.n_solves += 1
        if self.size:
            fast = self._fast(s)
            if fast is not None and fast[2] <= self.tol:
                return fast[0], fast[1]
            y, res = self._reduced(s)
            if res <= self.tol:
                p = self._proj
                g = self._vs.T @ y
                dz = (-2.0 * s) * p["L"] + 1j * p["D"]
                return g, -(y.T @ (dz @ y))
        if self.sparse:
            # complex symmetric: a symmetric ordering with diagonal pivots, checked
            y = solve_symmetric(self._matrix(s), self.S.astype(complex),
                                f"the fluid operator H - s^2 L + isD at s = {s:.6g}")
        else:
            y = sla.solve(self._matrix(s), self.S.astype(complex), assume_a="sym")
        self.n_factorizations += 1
        self._enrich(y)
        g = self.S.T @ y
        dg = -(y.T @ ((-2.0 * s) * (self.L @ y) + 1j * (self.D @ y)))
        return g, dg
