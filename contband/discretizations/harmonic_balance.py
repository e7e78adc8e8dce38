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

This module holds the layout, the AFT and the residual; the Jacobian's assembly is in
:mod:`~contband.discretizations.jacobian_assembly`, the orderings of the sparse
factorization in :mod:`~contband.discretizations.dof_ordering` and the truncation
estimate :meth:`~HarmonicBalance.epsilon2` in :mod:`~contband.discretizations.truncation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, final

import numpy as np
import scipy.sparse as sp

from contband._core.checks import flag, instance, integer
from contband._core.errors import ParameterError
from contband.discretizations import _fft, _model
from contband.discretizations._base import Discretization
from contband.discretizations.dof_ordering import FactorOrdering, _dof_band_order, _dof_bandwidth
from contband.discretizations.jacobian_assembly import JacobianAssembly
from contband.discretizations.truncation import TruncationEstimate, _k_eps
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


#: Largest harmonic count of every analysis (``harmonics``, ``h_range``, ``h_max``,
#: :class:`~contband.analyses.harmonic_control.HarmonicControl`) and of the command line
#: (``--harmonics``, ``--h-range``, ``--h-max``): the one bound of the quantity. Below it the
#: memory estimate of the model decides (``System.analysis_memory`` at the error estimate's
#: count, checked before an analysis starts): Duffing at H = 512 needs 63 MiB, the 22-DOF
#: string 29.6 GiB (refused on a machine with less).
MAX_HARMONICS = 512
#: Largest count of a discretization: room above :data:`MAX_HARMONICS` for the count the
#: error estimate of a solution with MAX_HARMONICS harmonics is measured with
#: (:math:`H' = H + \max(2, \lfloor H/4 \rfloor)`, ``HarmonicControl.beyond``).
MAX_DISCRETIZATION_HARMONICS = MAX_HARMONICS + MAX_HARMONICS // 4


@final
class HarmonicBalance(JacobianAssembly, TruncationEstimate, FactorOrdering, Discretization):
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
        self.n_harmonics = h = integer("n_harmonics", n_harmonics, 1,
                                       MAX_DISCRETIZATION_HARMONICS)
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

    @staticmethod
    def minimum_n_time(system: System, n_harmonics: int, degree: int | None = None) -> int:
        """Fewest AFT samples that keep ``n_harmonics`` alias-free: ``(p + 1) H + 1``.

        ``p`` is the polynomial degree of the nonlinear force (``2H + 1`` for a linear
        system, where the samples only represent the motion).
        """
        p = int(system.nonlinearity_degree if degree is None else degree)
        return (p + 1) * n_harmonics + 1 if system.is_nonlinear else 2 * n_harmonics + 1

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
        # a matrix on the plan shares only its read-only index arrays (its values are its
        # own): the bordered matrices and block eliminations built on it recognise the
        # pattern by their address instead of comparing 1e6 indices per Jacobian
        out["jac_x"] = jac.tocsr() if sp.issparse(jac) else jac
        self._last = (np.array(x, dtype=float), omega, xi, out["residual"].copy())
        return Evaluation(**out)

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

    # -- linear DOF groups -------------------------------------------------------------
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
