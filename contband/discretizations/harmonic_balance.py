"""Harmonic balance: the Fourier--Galerkin--Newton method of [KL09] §3 with AFT.

A periodic motion of base frequency :math:`\\omega` is written in :math:`\\tau = \\omega t`
([KL09] Eq. 15, here for the displacements)

.. math::

    q(\\tau) = a_0 + \\sum_{k=1}^{H} \\left[a_k\\cos k\\tau + b_k\\sin k\\tau\\right],

and the residual of [KL09] Eq. 11,

.. math::

    R(\\tau) = \\omega^2 M q'' + \\omega (C - \\xi M) q' + K q + f_{nl}(q, \\omega q')
               + Z(\\omega) q - f_{ext}(\\tau),

is projected on the same basis (Galerkin). :math:`\\xi` is the extended-periodic-motion
(EPMC) damping that makes free vibration of dissipative systems periodic; it is zero for
forced problems. The nonlinear force is evaluated in the time domain on ``n_time``
samples and transformed back (alternating frequency--time, AFT), and its Jacobian is the
exact chain rule through the same transforms, built from the Fourier coefficients of the
tangent :math:`\\partial f_{nl}/\\partial q(\\tau)` ([KL09] Eqs. 12--13).

Coefficient layout: a state ``x`` is the row-major flattening of an array of shape
``(2H + 1, n_dof)`` whose rows are :math:`a_0, a_1, b_1, a_2, b_2, \\ldots`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, final

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.checks import flag, instance, integer
from contband._core.errors import ParameterError
from contband.discretizations import _fft, _model
from contband.discretizations._base import Discretization
from contband.systems._base import System


@dataclass(frozen=True)
class Evaluation:
    """Residual of a harmonic-balance state and its exact derivatives.

    Attributes
    ----------
    residual
        :math:`R`, shape ``(size,)``.
    jac_x
        :math:`\\partial R/\\partial x`: dense ``(size, size)`` or scipy sparse CSR, or ``None``.
    dr_domega
        :math:`\\partial R/\\partial\\omega`, or ``None``.
    dr_dxi
        :math:`\\partial R/\\partial\\xi`, or ``None``.
    dr_dparam
        :math:`\\partial R/\\partial p` for the requested parameter, or ``None``.
    """

    residual: np.ndarray
    jac_x: Any = None
    dr_domega: np.ndarray | None = None
    dr_dxi: np.ndarray | None = None
    dr_dparam: np.ndarray | None = None


def harmonic_operators(n_harmonics: int) -> tuple[np.ndarray, np.ndarray]:
    """Real operators on the coefficient rows: :math:`d/d\\tau` and :math:`d^2/d\\tau^2`.

    ``(D @ X)`` holds the coefficients of :math:`q'` when ``X`` holds those of :math:`q`:
    :math:`a_k' = k b_k`, :math:`b_k' = -k a_k`.
    """
    r = 2 * n_harmonics + 1
    d = np.zeros((r, r))
    k = np.arange(1, n_harmonics + 1)
    d[2 * k - 1, 2 * k] = k
    d[2 * k, 2 * k - 1] = -k
    return d, d @ d


#: Largest harmonic count of a discretization (the analyses' memory check decides below).
MAX_HARMONICS = 512


@final
class HarmonicBalance(Discretization):
    """Harmonic balance with AFT evaluation of the nonlinear forces.

    Parameters
    ----------
    system
        The mechanical model.
    n_harmonics
        :math:`H`, number of harmonics retained (``1 <= H``).
    n_time
        Number of time samples of the AFT. The default is the smallest fast FFT
        length ``>= (p + 2) H + 1`` for a polynomial nonlinearity of degree ``p``:
        the retained harmonics are then alias-free (needs ``(p + 1) H + 1``) and the
        harmonics ``H < k <= 2H`` used by :meth:`epsilon2` are observable unaliased.
        A given ``n_time`` must be at least ``(p + 1) H + 1`` for a nonlinear system
        (``2H + 1`` for a linear one); :meth:`epsilon2` then samples on its own grid
        where ``n_time`` is too coarse for it, and :meth:`resize` keeps the given
        number of samples per harmonic.
    nonlinearity_degree
        Polynomial degree :math:`p` of :math:`f_{nl}`; default: the system's
        ``nonlinearity_degree`` (3 for the string and Duffing).
    sparse
        Assemble the Jacobian as a sparse matrix (solved in the banded
        :meth:`factor_order`). Default: when the system's matrices are sparse, or the HB
        system has at least :attr:`SPARSE_MIN_SIZE` unknowns and a narrow DOF coupling
        (relative bandwidth :attr:`SPARSE_MAX_BANDWIDTH`); dense otherwise, e.g. for modal
        damping, which couples every DOF (measured crossover:
        studies/benchmarks/bench_solver.py).
    """

    def __init__(
        self,
        system: System,
        n_harmonics: int,
        n_time: int | None = None,
        nonlinearity_degree: int | None = None,
        sparse: bool | None = None,
    ) -> None:
        instance("system", system, System, "a contband System")
        super().__init__(system)
        self.n_harmonics = h = integer("n_harmonics", n_harmonics, 1, MAX_HARMONICS)
        self.nonlinearity_degree = integer(
            "nonlinearity_degree", system.nonlinearity_degree if nonlinearity_degree is None
            else nonlinearity_degree, 1, 64)
        if sparse is not None:
            sparse = flag("sparse", sparse)
        # harmonics H < k <= k_eps are used by epsilon2 (at least two of them, so that odd
        # nonlinearities are seen at H = 1); they and the retained ones must be unaliased
        from scipy.fft import next_fast_len  # scipy.fft (and scipy.special) on first use

        self._n_eps = next_fast_len(max(self.nonlinearity_degree * h + _k_eps(h) + 1,
                                        4 * h + 1))
        #: whether ``n_time`` was given (then :meth:`resize` keeps samples per harmonic)
        self.n_time_given = n_time is not None
        if n_time is None:
            n_time = self._n_eps
        else:
            n_min = self.minimum_n_time(system, h, self.nonlinearity_degree)
            n_time = integer("n_time", n_time, 1, 1 << 24)
            if n_time < n_min:
                why = (f"(p + 1) n_harmonics + 1 = {n_min} for a nonlinearity of degree "
                       f"p = {self.nonlinearity_degree}: fewer samples alias the retained "
                       "harmonics" if system.is_nonlinear
                       else f"2 n_harmonics + 1 = {n_min}")
                raise ParameterError(f"n_time must be an integer >= {why}; got {n_time!r}")
        self.n_time = int(n_time)
        self.n_dof = system.n_dof
        self._m = system.mass()
        self._c = system.damping()
        self._k = system.stiffness()
        self._me = system.epmc_matrix()
        _model.matrices(system, mass=self._m, damping=self._c, stiffness=self._k,
                        epmc_matrix=self._me)
        self._d, self._d2 = harmonic_operators(h)
        self._pr, self._pc = (np.asarray(a) for a in system.tangent_pattern)
        self._sparse_auto = sparse is None
        self.sparse = self._choose_sparse() if sparse is None else bool(sparse)
        self._build_jacobian_tables()
        self._fext = self._excitation_coefficients(system.excitation())

    #: Sparse (banded) solves when the HB system has at least this many unknowns and the
    #: DOF coupling a relative bandwidth of at most :attr:`SPARSE_MAX_BANDWIDTH`
    #: (studies/benchmarks/bench_solver.py measures the crossover).
    SPARSE_MIN_SIZE = 300
    SPARSE_MAX_BANDWIDTH = 0.35

    def _choose_sparse(self) -> bool:
        """Sparse when the matrices are, or the DOF coupling is narrow enough to pay off."""
        if any(sp.issparse(a) for a in (self._m, self._c, self._k)):
            return True
        n = self.n_dof
        if self.size < self.SPARSE_MIN_SIZE or n < 4:
            return False
        band = _dof_bandwidth(self.coupling(), _dof_band_order(self.coupling()))
        return (band + 1) / n <= self.SPARSE_MAX_BANDWIDTH

    # -- sizes and layout ------------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of real unknowns, :math:`n(2H + 1)`."""
        return self.n_dof * (2 * self.n_harmonics + 1)

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """View ``x`` as the coefficient array of shape ``(2H + 1, n_dof)``."""
        return np.asarray(x).reshape(2 * self.n_harmonics + 1, self.n_dof)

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

    @staticmethod
    def minimum_n_time(system: System, n_harmonics: int, degree: int | None = None) -> int:
        """Fewest AFT samples that keep ``n_harmonics`` alias-free: ``(p + 1) H + 1``.

        ``p`` is the polynomial degree of the nonlinear force (``2H + 1`` for a linear
        system, where the samples only represent the motion).
        """
        p = int(system.nonlinearity_degree if degree is None else degree)
        return (p + 1) * n_harmonics + 1 if system.is_nonlinear else 2 * n_harmonics + 1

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

    def resize(self, n_harmonics: int) -> HarmonicBalance:
        """A discretization of the same system with ``n_harmonics`` harmonics.

        A given ``n_time`` is scaled with the harmonic count (the same samples per
        harmonic, at least :meth:`minimum_n_time`); the default stays the default. The
        sparse/dense choice is made again for the new size unless it was given.
        """
        n_time = None
        if self.n_time_given:
            n_time = max(int(round(self.n_time * n_harmonics / self.n_harmonics)),
                         self.minimum_n_time(self.system, n_harmonics,
                                             self.nonlinearity_degree))
        return HarmonicBalance(self.system, n_harmonics, n_time,
                               nonlinearity_degree=self.nonlinearity_degree,
                               sparse=None if self._sparse_auto else self.sparse)

    def with_system(self, system: System) -> HarmonicBalance:
        """The same settings applied to another system (e.g. changed parameters)."""
        return HarmonicBalance(system, self.n_harmonics, self.n_time,
                               self.nonlinearity_degree, self.sparse)

    @staticmethod
    def pad(x: np.ndarray, n_dof: int, n_harmonics: int) -> np.ndarray:
        """Zero-pad or truncate a state (flattened or 2-D) to ``n_harmonics``.

        Padding is exact: the Fourier series is unchanged. Truncation drops the
        harmonics above ``n_harmonics``.
        """
        x2 = np.asarray(x).reshape(-1, n_dof)
        rows = 2 * n_harmonics + 1
        out = np.zeros((rows, n_dof))
        m = min(rows, x2.shape[0])
        out[:m] = x2[:m]
        return out.ravel()

    def _excitation_coefficients(self, excitations) -> np.ndarray:
        f = np.zeros((2 * self.n_harmonics + 1, self.n_dof))
        for e in excitations:
            if e.harmonic > self.n_harmonics:
                raise ParameterError(
                    f"the excitation has harmonic {e.harmonic} but n_harmonics = "
                    f"{self.n_harmonics}; use n_harmonics >= {e.harmonic}"
                )
            if e.harmonic == 0:
                f[0] += e.cos
            else:
                f[2 * e.harmonic - 1] += e.cos
                f[2 * e.harmonic] += e.sin
        return f

    # -- AFT -------------------------------------------------------------------------
    #: Below this ``n_time * (2H + 1)`` the transforms are matrix products (their FFT call
    #: overhead exceeds the arithmetic; same values to rounding).
    DFT_MATRIX_MAX = 1024

    def _dft(self):
        """Real DFT matrices (synthesis, analysis, tangent analysis) for small sizes, or None."""
        if "_dft_m" not in self.__dict__:
            h, n_t = self.n_harmonics, self.n_time
            self._dft_m = None
            if n_t * (2 * h + 1) <= self.DFT_MATRIX_MAX:
                tau = 2.0 * np.pi * np.arange(n_t) / n_t
                ph = np.multiply.outer(tau, np.arange(1, h + 1))
                synth = np.ones((n_t, 2 * h + 1))
                synth[:, 1::2], synth[:, 2::2] = np.cos(ph), np.sin(ph)
                anal = np.empty((2 * h + 1, n_t))
                anal[0] = 1.0 / n_t
                anal[1:] = (2.0 / n_t) * synth[:, 1:].T
                pm = np.multiply.outer(np.arange(2 * h + 1), tau)
                tang = np.concatenate([np.cos(pm), -np.sin(pm)]) / n_t
                self._dft_m = (synth, anal, tang)
        return self._dft_m

    def _to_time(self, X: np.ndarray, n_time: int | None = None) -> np.ndarray:
        """Samples :math:`q(\\tau_j)`, :math:`\\tau_j = 2\\pi j/N`, of coefficients ``X``.

        ``N`` is ``n_time`` (default: the AFT's own sample count).
        """
        if n_time is None or n_time == self.n_time:
            dft = self._dft()
            if dft is not None:
                return dft[0] @ X
        h, n_t = self.n_harmonics, self.n_time if n_time is None else n_time
        c = np.empty((h + 1, X.shape[1]), dtype=complex)
        c[0] = X[0]
        c[1:] = 0.5 * (X[1::2] - 1j * X[2::2])
        return _fft.irfft(c * n_t, n_t)

    def samples(self, X: np.ndarray, n_samples: int) -> np.ndarray:
        """Values of the coefficient rows ``X`` (any number of columns) at ``n_samples`` phases.

        :math:`\\tau_j = 2\\pi j/N`, ``N = n_samples >= 2H + 1``; one inverse FFT.
        """
        X = np.asarray(X, dtype=float)
        X2 = X.reshape(X.shape[0], -1)
        h = (X2.shape[0] - 1) // 2
        c = np.zeros((n_samples // 2 + 1, X2.shape[1]), dtype=complex)
        c[0] = X2[0]
        c[1:h + 1] = 0.5 * (X2[1::2] - 1j * X2[2::2])
        q = np.fft.irfft(c * n_samples, n_samples, axis=0)
        return q.reshape((n_samples,) + X.shape[1:])

    def _to_frequency(self, f: np.ndarray, n_harmonics: int | None = None) -> np.ndarray:
        """Real Fourier coefficients (rows :math:`a_0, a_1, b_1, \\ldots`) of samples ``f``."""
        h = self.n_harmonics if n_harmonics is None else n_harmonics
        dft = self._dft()
        if dft is not None and h == self.n_harmonics:
            return (dft[1] @ f.reshape(f.shape[0], -1)).reshape((2 * h + 1,) + f.shape[1:])
        c = _fft.rfft(f)[: h + 1] / self.n_time
        out = np.empty((2 * h + 1,) + f.shape[1:])
        out[0] = c[0].real
        out[1::2] = 2.0 * c[1:].real
        out[2::2] = -2.0 * c[1:].imag
        return out

    def _build_jacobian_tables(self) -> None:
        """Index and weight tables mapping tangent Fourier coefficients to Jacobian blocks.

        With :math:`\\hat c_m` the complex coefficients of a tangent :math:`T(\\tau)`,
        the Galerkin projection of :math:`T(\\tau)\\,\\delta q(\\tau)` couples harmonic rows
        ``r`` and columns ``s`` through :math:`\\hat c_{|k-l|}` and :math:`\\hat c_{k+l}`
        (product-to-sum formulas). Each entry is
        ``a1 Re c[m1] + b1 Im c[m1] + a2 Re c[m2] + b2 Im c[m2]``.
        """
        h = self.n_harmonics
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
        self._idx1 = np.where(use_im1, m1 + off, m1)
        self._idx2 = np.where(use_im2, m2 + off, m2)
        self._w1 = np.where(use_im1, b1, a1)[..., None]
        self._w2 = np.where(use_im2, b2, a2)[..., None]
        # flat positions of the pattern blocks (r, s, p) in the dense Jacobian, and the
        # same gathers per Jacobian entry sorted by position: the dense Jacobian is then
        # written in memory order from a cache-resident coefficient array
        n, nnz = self.n_dof, len(self._pr)
        rows = np.arange(r)[:, None, None] * n + self._pr[None, None, :]
        cols = np.arange(r)[None, :, None] * n + self._pc[None, None, :]
        flat = (rows * (r * n) + cols).ravel()
        order = np.argsort(flat, kind="stable")
        self._flat, self._order = flat[order], order
        # the weights are 0, +-1 or +-2: fold them into the gather as rows of the stacked
        # [c, -c, 2c, -2c, 0] (no weight arrays, no multiplications; int32 indices)
        slot = {1.0: 0, -1.0: 1, 2.0: 2, -2.0: 3, 0.0: 4}
        rows2 = 2 * r  # rows of [Re c; Im c]
        for name, idx, w in (("_gc1", self._idx1, self._w1[..., 0]),
                             ("_gc2", self._idx2, self._w2[..., 0])):
            code = np.vectorize(slot.__getitem__, otypes=[np.int64])(w)
            g = ((code * rows2 + idx)[..., None] * nnz + np.arange(nnz)).ravel()[order]
            setattr(self, name, g.astype(np.int32 if g.max(initial=0) < 2**31 else np.int64))
        self._flat = self._flat.astype(np.int32 if (r * n) ** 2 < 2**31 else np.int64)
        # harmonic blocks of the linear part: (row, col, kind) with kind 0: K - (k w)^2 M,
        # 1: +k w (C - xi M), 2: -k w (C - xi M)
        k = np.arange(1, h + 1)
        self._lin_rows = np.concatenate([[0], 2 * k - 1, 2 * k, 2 * k - 1, 2 * k])
        self._lin_cols = np.concatenate([[0], 2 * k - 1, 2 * k, 2 * k, 2 * k - 1])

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

    # -- residual and Jacobian ---------------------------------------------------------
    def external_force(self) -> np.ndarray:
        """Coefficients of :math:`f_{ext}`, shape ``(2H + 1, n_dof)``."""
        return self._fext

    def evaluate(
        self,
        x: np.ndarray,
        omega: float,
        xi: float = 0.0,
        *,
        jacobian: bool = False,
        parameter: str | None = None,
    ) -> Evaluation:
        """Residual, and with ``jacobian=True`` all first derivatives.

        Parameters
        ----------
        x
            State, shape ``(size,)``.
        omega
            Base angular frequency :math:`\\omega`.
        xi
            EPMC damping :math:`\\xi` (adds :math:`-\\xi M\\dot q`).
        jacobian
            Also return :math:`\\partial R/\\partial x`, :math:`\\partial R/\\partial\\omega` and
            :math:`\\partial R/\\partial\\xi`.
        parameter
            Name of a continuable system parameter whose derivative is wanted.
        """
        last = self.__dict__.get("_last")
        if not jacobian and parameter is None and last is not None and last[1] == omega \
                and last[2] == xi and np.array_equal(last[0], x):
            # the residual of the last Jacobian evaluation: correctors ask for both
            return Evaluation(residual=last[3].copy())
        sysm = self.system
        X = self.coefficients(x)
        D, D2 = self._d, self._d2
        Xd, Xdd = D @ X, D2 @ X
        M, C, K, Me = self._m, self._c, self._k, self._me
        # each matrix product once: the residual and dR/domega, dR/dxi share them
        xm, xc = _rmul(Xdd, M), _rmul(Xd, C)
        xme = _rmul(Xd, Me) if xi != 0.0 or jacobian else None
        res = omega**2 * xm + omega * xc + _rmul(X, K) - self._fext
        if xi != 0.0:
            res -= (omega * xi) * xme
        nonlinear = sysm.is_nonlinear
        if nonlinear:
            n = self.n_dof
            both = self._to_time(np.concatenate([X, Xd], axis=1))  # q and dq/dtau, one FFT
            q, qd = both[:, :n], omega * both[:, n:]
            res += self._to_frequency(_model.force(sysm, q, qd))
        ops = self._harmonic_ops(omega) if sysm.has_harmonic_operator else None
        if ops is not None:
            res += self._apply_ops(X, [None if o is None else o[0] for o in ops])
        out: dict[str, Any] = {"residual": res.ravel()}
        if parameter is not None:
            out["dr_dparam"] = self._parameter_derivative(parameter, X, Xd, Xdd, omega, xi,
                                                          q if nonlinear else None,
                                                          qd if nonlinear else None)
        if not jacobian:
            return Evaluation(**out)
        drdw = 2.0 * omega * xm + xc
        if xi != 0.0:
            drdw -= xi * xme
        out["dr_dxi"] = (-omega * xme).ravel()
        dfdq, dfdqd = (_model.tangent(sysm, q, qd, len(self._pr)) if nonlinear
                       else (None, None))
        if nonlinear and dfdqd is None and not self.sparse:
            jac = self._dense_tangent_jacobian(dfdq, omega, xi)  # fast paths
        elif nonlinear and dfdqd is None:
            # on the plan's arrays: the harmonic operators are added in place, and the
            # matrix handed out gets its own index arrays below
            jac = self._sparse_tangent_jacobian(dfdq, omega, xi)
        else:
            jac = self._linear_jacobian(omega, xi)
            if nonlinear:
                jac = self._add_velocity_tangent(jac, dfdq, dfdqd, Xd, omega, drdw)
        if ops is not None:
            drdw += self._apply_ops(X, [None if o is None else o[1] for o in ops])
            jac = self._add_ops_jacobian(jac, [None if o is None else o[0] for o in ops])
        out["dr_domega"] = drdw.ravel()
        if self._on_plan(jac):  # hand out a matrix that shares nothing with the plan
            jac = sp.csr_matrix((jac.data, jac.indices.copy(), jac.indptr.copy()),
                                shape=jac.shape)
        out["jac_x"] = jac.tocsr() if sp.issparse(jac) else jac
        self._last = (np.array(x, dtype=float), omega, xi, out["residual"].copy())
        return Evaluation(**out)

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
        pattern, inverse = np.unique(np.concatenate(keys), return_inverse=True)
        edges = np.cumsum([0] + [k.size for k in keys])
        inv = [inverse[a:b] for a, b in zip(edges[:-1], edges[1:])]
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
        self._plan = dict(pattern=pattern, indices=indices, indptr=indptr, data=data,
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
            a2, a1, a1x, a0 = plan["data"]
            data = omega**2 * a2
            data += a0
            data += omega * a1
            if xi != 0.0:
                data -= (omega * xi) * a1x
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

    def _harmonic_ops(self, omega: float):
        """``[(Z_k, dZ_k/domega) or None for k = 0..H]`` from the system's hook."""
        return [self.system.harmonic_operator(k, omega) for k in range(self.n_harmonics + 1)]

    def _apply_ops(self, X: np.ndarray, zs) -> np.ndarray:
        """Coefficients of :math:`Z_k \\hat q_k` for complex :math:`\\hat q_k = a_k - i b_k`."""
        out = np.zeros_like(X)
        if zs[0] is not None:
            out[0] = np.real(zs[0] @ X[0])
        for k in range(1, self.n_harmonics + 1):
            if zs[k] is None:
                continue
            y = zs[k] @ (X[2 * k - 1] - 1j * X[2 * k])
            out[2 * k - 1], out[2 * k] = y.real, -y.imag
        return out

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
                    jac.data += np.bincount(pos, data, jac.data.size)
                    return jac
            return (jac + sp.coo_matrix((data, (rows, cols)), shape=(r * n, r * n))).tocoo()
        j4 = jac.reshape(r, n, r, n)
        for i, j, blk in blocks:
            j4[i, :, j, :] += blk.toarray() if sp.issparse(blk) else blk
        return jac

    def _parameter_derivative(self, name, X, Xd, Xdd, omega, xi, q, qd) -> np.ndarray:
        sysm = self.system
        sysm.require_continuable(name)
        der, dfn = _model.parameter_derivatives(sysm, name, q, qd)
        out = np.zeros_like(X)
        if der.dM is not None:
            out += omega**2 * _rmul(Xdd, der.dM)
        if der.dC is not None:
            out += omega * _rmul(Xd, der.dC)
        dme = der.dMxi
        if dme is None and type(sysm).epmc_matrix is System.epmc_matrix:
            dme = der.dM
        if dme is not None and xi != 0.0:
            out -= xi * omega * _rmul(Xd, dme)  # EPMC term -xi omega M_xi q'
        if der.dK is not None:
            out += _rmul(X, der.dK)
        if der.dexcitation:
            out -= self._excitation_coefficients(der.dexcitation)
        if dfn is not None:
            out += self._to_frequency(dfn)
        if sysm.has_harmonic_operator:
            dz = [sysm.harmonic_operator_derivative(name, k, omega)
                  for k in range(self.n_harmonics + 1)]
            out += self._apply_ops(X, dz)
        return out.ravel()

    # -- error estimate ------------------------------------------------------------------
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
                    qk = -_eliminated_solve(sp.csr_matrix(z), rk, struct, groups)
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

    def _linear_groups(self) -> list[np.ndarray]:
        """The system's linear DOF groups (empty when it has none)."""
        groups = self.system.linear_dofs()
        if groups is None:
            return []
        if isinstance(groups, np.ndarray) and groups.ndim == 1:
            return [groups]
        return [np.asarray(g) for g in groups]

    # -- public views for the analyses (Hill's method, the tangent's blocks) ----------------
    @property
    def matrices(self) -> tuple:
        """``(M, C, K, M_xi)``: the system's mass, damping, stiffness and EPMC matrices."""
        return self._m, self._c, self._k, self._me

    @property
    def derivative_operator(self) -> np.ndarray:
        r""":math:`D`, ``(2H + 1, 2H + 1)``: the coefficients of :math:`dq/d\tau` are ``D @ X``."""
        return self._d

    @property
    def tangent_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the entries of the nonlinear tangent (the system's pattern)."""
        return self._pr, self._pc

    def to_time(self, X: np.ndarray) -> np.ndarray:
        r"""Samples :math:`q(\tau_j)` of coefficients ``X`` at the AFT's ``n_time`` phases."""
        return self._to_time(X)

    def add_tangent_blocks(self, jac, samples: np.ndarray):
        r"""Add the Galerkin blocks of a time-varying tangent to the matrix ``jac``.

        ``samples`` ``(n_time, nnz)`` are the tangent's entries on :attr:`tangent_pattern`
        at the AFT's phases (e.g. :math:`\partial f_{nl}/\partial\dot q`). A dense
        ``jac`` is changed in place; returns the result (a new COO matrix for a sparse one).
        """
        return self._add_pattern_blocks(jac, self._harmonic_jacobian(samples))

    def harmonic_operators_at(self, omega: float) -> list:
        """``[(Z_k, dZ_k/domega) or None for k = 0..H]``: the system's harmonic operators."""
        return self._harmonic_ops(omega)

    def linear_groups(self) -> list[np.ndarray]:
        """The system's linear DOF groups (:meth:`System.linear_dofs`; empty when none)."""
        return self._linear_groups()

    # -- reconstruction ------------------------------------------------------------------
    def time_history(self, x: np.ndarray, omega: float, n_samples: int = 256):
        """One period of :math:`q(t)`: times ``t`` and ``q`` of shape ``(n_samples, n_dof)``."""
        X = self.coefficients(x)
        tau = 2.0 * np.pi * np.arange(n_samples) / n_samples
        return tau / omega, synthesize(X, tau)

    def metadata(self) -> dict[str, Any]:
        """Harmonic count, sample count and polynomial degree."""
        return {"discretization": "HarmonicBalance", "n_harmonics": self.n_harmonics,
                "n_time": self.n_time, "nonlinearity_degree": self.nonlinearity_degree,
                "fft": "pyfftw" if _fft.HAS_PYFFTW else "numpy", "sparse": self.sparse}


def _k_eps(h: int) -> int:
    """Highest harmonic of the :meth:`HarmonicBalance.epsilon2` estimate (at least H + 2)."""
    return max(2 * h, h + 2)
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


def _eliminated_solve(z, rk: np.ndarray, struct: np.ndarray, groups) -> np.ndarray:
    """Structural part of :math:`z^{-1}r` for a load ``r`` on the structural DOFs only.

    The linear groups are eliminated one by one (a group that does not couple to the
    structure stays unloaded and is skipped): the Schur complement on ``struct``.
    """
    zr = z[struct]
    schur = zr[:, struct].toarray().astype(complex)
    for g in groups:
        z_gs = z[g][:, struct].tocsc()
        cols = np.flatnonzero(np.diff(z_gs.indptr))
        if not cols.size:
            continue
        x = spla.splu(z[g][:, g].tocsc().astype(complex)).solve(
            z_gs[:, cols].toarray().astype(complex))
        schur[:, cols] -= zr[:, g] @ x
    return np.linalg.solve(schur, rk[struct])


def _real(a):
    return a.real if sp.issparse(a) else np.real(a)


def _imag(a):
    return a.imag if sp.issparse(a) else np.imag(a)


def _rmul(X: np.ndarray, A) -> np.ndarray:
    """Apply matrix ``A`` to every coefficient row: rows of ``X @ A.T``."""
    if sp.issparse(A):
        return np.asarray((A @ X.T).T)
    return X @ A.T


def synthesize(X: np.ndarray, tau: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Evaluate a real Fourier series (rows :math:`a_0, a_1, b_1, \\ldots`) at phases ``tau``.

    Works for any ``tau`` (not only FFT grids); ``derivative`` gives
    :math:`d^j q/d\\tau^j`. Returns shape ``tau.shape + X.shape[1:]``.
    """
    X = np.asarray(X)
    h = (X.shape[0] - 1) // 2
    k = np.arange(1, h + 1)
    tau = np.asarray(tau, dtype=float)
    ph = np.multiply.outer(tau, k)
    cos, sin = np.cos(ph), np.sin(ph)
    a, b = X[1::2], X[2::2]
    kd = k.astype(float) ** derivative
    # d^j/dtau^j of cos/sin rotates by j quarter periods
    rot = derivative % 4
    ca, sa = [(cos, sin), (-sin, cos), (-cos, -sin), (sin, -cos)][rot]
    out = np.tensordot(ca * kd, a, axes=(-1, 0)) + np.tensordot(sa * kd, b, axes=(-1, 0))
    if derivative == 0:
        out = out + X[0]
    return out
