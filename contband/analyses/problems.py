"""Continuation problems built from a harmonic-balance discretization.

Each class satisfies :class:`~contband._core.protocols.ContinuationProblem`: it maps
unknowns ``u`` and one parameter ``lam`` to a square residual with exact Jacobians.

============================  ===========================  ==========================
problem                       unknowns ``u``               parameter ``lam``
============================  ===========================  ==========================
:class:`ForcedResponse`       coefficients :math:`x`       :math:`\\omega`
:class:`Backbone`             :math:`\\psi, \\omega, \\xi`     :math:`\\ln a`
:class:`ForcedParameter`      :math:`x`                    system parameter, fixed :math:`\\omega`
:class:`FreeParameter`        :math:`\\psi, \\omega, \\xi`     system parameter, fixed :math:`A`
:class:`FreeFrequency`        :math:`\\psi, a, \\xi`         system parameter, fixed :math:`\\omega`
============================  ===========================  ==========================

For free vibration the physical coefficients are :math:`x = a\\psi` (Krack's extended
periodic motion concept, as in NLvib): the shape :math:`\\psi` stays of order one while
the amplitude :math:`a` spans decades, and the residual is divided by :math:`a`. Two
scalar conditions close the system, on the reference DOF ``r``:

* phase: :math:`\\dot q_r(0) = 0`, i.e. :math:`\\sum_k k\\,\\psi_{b_k, r} = 0`;
* amplitude: :math:`q_r(0) - \\bar q_r = a`, i.e. :math:`\\sum_{k\\ge1}\\psi_{a_k, r} = 1`
  (:class:`Backbone`, :class:`FreeFrequency`: smooth, and :math:`a` is only a path
  parameter; the reported amplitude is computed from the solution), or
  :math:`\\max_\\tau|\\psi_r(\\tau)| = 1` (:class:`FreeParameter`: with :math:`a` fixed to
  the requested amplitude, the *reported* amplitude :math:`A = \\max_\\tau|q_r|` is held
  exactly; its derivative is that of :func:`~contband.analyses.amplitude.peak_gradient`).

The EPMC damping :math:`\\xi` (term :math:`-\\xi M\\dot q`) is the extra unknown that
absorbs the rank deficiency of conservative systems (the energy identity makes one
HB equation dependent); it converges to zero for conservative systems and to the
modal damping :math:`2\\zeta\\omega` otherwise (physics notes §5).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contband._core.linalg import append_borders
from contband.analyses.amplitude import peak_gradient
from contband.discretizations.harmonic_balance import HarmonicBalance


def _augment(j_x, cols: list[np.ndarray], rows: list[np.ndarray]):
    """``[[J_x, cols...], [rows..., 0]]`` with the extra rows of length ``size + len(cols)``."""
    m = len(cols)
    if sp.issparse(j_x) and m and len(rows) == m:
        return append_borders(j_x, np.column_stack(cols), np.vstack(rows))
    if sp.issparse(j_x):
        c = sp.csr_matrix(np.column_stack(cols)) if m else None
        r = sp.csr_matrix(np.vstack(rows))
        top = sp.hstack([j_x, c]) if m else j_x
        return sp.vstack([top, r]).tocsr()
    top = np.column_stack([j_x] + cols) if m else j_x
    return np.vstack([top, np.vstack(rows)])


def _coefficient_weights(hb: HarmonicBalance) -> np.ndarray:
    """Arclength weights of the HB coefficients: the inverse DOF scales, every harmonic."""
    return np.tile(1.0 / np.asarray(hb.system.dof_scale(), dtype=float),
                   2 * hb.n_harmonics + 1)


class _HBProblem:
    """Shared parts: the discretization, its resizing and weights."""

    def __init__(self, hb: HarmonicBalance, weights: np.ndarray) -> None:
        self.hb = hb
        self.weights = np.asarray(weights, dtype=float)

    @property
    def n_harmonics(self) -> int:
        """Harmonics of the discretization."""
        return self.hb.n_harmonics

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Fixed weights of the unknowns and the parameter."""
        return self.weights

    #: Free vibration (autonomous): the phase is free and trivial multipliers exist.
    autonomous = False

    def hb_at(self, lam: float) -> HarmonicBalance:
        """The discretization at parameter ``lam`` (differs only for parameter problems)."""
        return self.hb

    @property
    def factor_blocks(self):
        """Linear-DOF blocks for block elimination (the HB coefficients come first in ``u``)."""
        return self.hb.factor_blocks()

    @property
    def factor_pencils(self):
        """The blocks' pencils :math:`K - sM` (:meth:`HarmonicBalance.factor_pencils`)."""
        return self.hb.factor_pencils()

    @property
    def factor_order(self):
        """Banded ordering of the unknowns for a sparse LU, or None.

        The HB coefficients DOF-major, the extra unknowns last; None when dense or when
        linear DOFs are eliminated block by block.
        """
        order = self.hb.factor_order()
        if order is None:
            return None
        return np.concatenate([order, np.arange(self.hb.size, self.size)])

    @property
    def factor_levels(self):
        """Unknowns per level of :attr:`factor_order` (the extra unknowns are the border)."""
        return self.hb.factor_levels()


class ForcedResponse(_HBProblem):
    """Forced response: :math:`R(x; \\omega) = 0`, continued in :math:`\\omega`."""

    def __init__(self, hb: HarmonicBalance, x_ref: float, omega_ref: float) -> None:
        w = np.append(_coefficient_weights(hb) / x_ref, 1.0 / omega_ref)
        super().__init__(hb, w)
        self.x_ref, self.omega_ref = x_ref, omega_ref

    @property
    def size(self) -> int:
        """Number of HB coefficients."""
        return self.hb.size

    def residual(self, u, lam):
        """HB residual at frequency ``lam``."""
        return self.hb.evaluate(u, lam).residual

    def jacobian(self, u, lam):
        """:math:`(\\partial R/\\partial x, \\partial R/\\partial\\omega)`."""
        ev = self.hb.evaluate(u, lam, jacobian=True)
        return ev.jac_x, ev.dr_domega

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        return u, lam, 0.0

    def resized(self, n_harmonics: int) -> ForcedResponse:
        """The same problem with another harmonic count."""
        return ForcedResponse(self.hb.resize(n_harmonics), self.x_ref, self.omega_ref)

    def convert(self, u, other: ForcedResponse) -> np.ndarray:
        """Map unknowns (or a tangent without its last entry) to ``other``'s size."""
        return HarmonicBalance.pad(u, self.hb.n_dof, other.n_harmonics)


class _FreeBase(_HBProblem):
    """Free vibration unknowns ``[psi, omega, xi]`` with phase and amplitude conditions."""

    autonomous = True

    def __init__(self, hb: HarmonicBalance, ref_dof: int, omega_ref: float,
                 lam_weight: float) -> None:
        n = hb.size
        w = np.ones(n + 3)
        w[:n] = _coefficient_weights(hb)
        w[n] = w[n + 1] = 1.0 / omega_ref
        w[-1] = lam_weight
        super().__init__(hb, w)
        self.ref_dof, self.omega_ref, self.lam_weight = ref_dof, omega_ref, lam_weight
        h, nd = hb.n_harmonics, hb.n_dof
        k = np.arange(1, h + 1)
        self._phase = np.zeros(n)
        self._phase[(2 * k) * nd + ref_dof] = k
        self._amp = np.zeros(n)
        self._amp[(2 * k - 1) * nd + ref_dof] = 1.0

    @property
    def size(self) -> int:
        """HB coefficients plus :math:`\\omega` and :math:`\\xi`."""
        return self.hb.size + 2

    def _split(self, u):
        n = self.hb.size
        return u[:n], u[n], u[n + 1]

    def _amplitude_condition(self, psi):
        """Value and gradient of the amplitude condition (here linear: ``sum a_k - 1``)."""
        return self._amp @ psi - 1.0, self._amp

    def _conditions(self, psi, jacobian: bool = False):
        """Phase and amplitude residuals, and with ``jacobian`` their rows (w.r.t. psi)."""
        g, grad = self._amplitude_condition(psi)
        values = np.array([self._phase @ psi, g])
        return (values, [self._phase, grad]) if jacobian else values

    def _free_residual(self, hb, psi, omega, xi, a):
        r = hb.evaluate(a * psi, omega, xi).residual / a
        return np.concatenate([r, self._conditions(psi)])

    def _free_jacobian(self, hb, psi, omega, xi, a, parameter=None):
        ev = hb.evaluate(a * psi, omega, xi, jacobian=True, parameter=parameter)
        zero = np.zeros(2)
        _, grads = self._conditions(psi, jacobian=True)
        rows = [np.concatenate([g, zero]) for g in grads]
        j_u = _augment(ev.jac_x, [ev.dr_domega / a, ev.dr_dxi / a], rows)
        return ev, j_u

    def resize_unknowns(self, u, n_harmonics: int) -> np.ndarray:
        """Pad or truncate ``[psi, omega, xi]`` to ``n_harmonics``."""
        psi, omega, xi = self._split(u)
        return np.concatenate([HarmonicBalance.pad(psi, self.hb.n_dof, n_harmonics),
                               [omega, xi]])


class Backbone(_FreeBase):
    """Free vibration (backbone, nonlinear normal mode), continued in :math:`\\lambda = \\ln a`."""

    def __init__(self, hb: HarmonicBalance, ref_dof: int, omega_ref: float) -> None:
        super().__init__(hb, ref_dof, omega_ref, 1.0)

    def residual(self, u, lam):
        """Scaled HB residual plus phase and amplitude conditions."""
        psi, omega, xi = self._split(u)
        return self._free_residual(self.hb, psi, omega, xi, np.exp(lam))

    def jacobian(self, u, lam):
        """Exact Jacobian; :math:`\\partial(R(a\\psi)/a)/\\partial\\ln a = J_x\\psi - R/a`."""
        psi, omega, xi = self._split(u)
        a = np.exp(lam)
        ev, j_u = self._free_jacobian(self.hb, psi, omega, xi, a)
        dlam = np.concatenate([ev.jac_x @ psi - ev.residual / a, [0.0, 0.0]])
        return j_u, dlam

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        psi, omega, xi = self._split(u)
        return np.exp(lam) * psi, omega, xi

    def resized(self, n_harmonics: int) -> Backbone:
        """The same problem with another harmonic count."""
        return Backbone(self.hb.resize(n_harmonics), self.ref_dof, self.omega_ref)

    def convert(self, u, other: Backbone) -> np.ndarray:
        """Map unknowns to ``other``'s harmonic count."""
        return self.resize_unknowns(u, other.n_harmonics)


class _ParameterMixin:
    """Rebuilds the discretization when the continued parameter changes (cached)."""

    name: str
    hb: HarmonicBalance

    @property
    def lam_bounds(self) -> tuple[float, float]:
        """Closed interval of the parameter where the system can be built (its allowed range).

        Continuers never evaluate the problem outside it and end a branch that reaches
        it with ``Status.LEFT_DOMAIN`` (an open end is replaced by the nearest float inside).
        """
        par = self.hb.system.parameter(self.name)
        lo, hi = float(par.lower), float(par.upper)
        if par.open_lower:
            lo = float(np.nextafter(lo, np.inf))
        if par.open_upper:
            hi = float(np.nextafter(hi, -np.inf))
        return lo, hi

    def hb_at(self, value: float) -> HarmonicBalance:
        """The discretization with the parameter set to ``value`` (cached)."""
        if getattr(self, "_cache_value", None) != value:
            self._cache_hb = self.hb.with_system(self.hb.system.with_params(**{self.name: value}))
            self._cache_value = value
        return self._cache_hb


class ForcedParameter(_ParameterMixin, _HBProblem):
    """Forced response at fixed :math:`\\omega`, continued in a system parameter."""

    def __init__(self, hb: HarmonicBalance, name: str, omega: float, x_ref: float,
                 p_ref: float) -> None:
        hb.system.require_continuable(name)
        w = np.append(_coefficient_weights(hb) / x_ref, 1.0 / p_ref)
        super().__init__(hb, w)
        self.name, self.omega, self.x_ref, self.p_ref = name, omega, x_ref, p_ref

    @property
    def size(self) -> int:
        """Number of HB coefficients."""
        return self.hb.size

    def residual(self, u, lam):
        """HB residual with the parameter set to ``lam``."""
        return self.hb_at(lam).evaluate(u, self.omega).residual

    def jacobian(self, u, lam):
        """:math:`(\\partial R/\\partial x, \\partial R/\\partial p)`."""
        ev = self.hb_at(lam).evaluate(u, self.omega, jacobian=True, parameter=self.name)
        return ev.jac_x, ev.dr_dparam

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        return u, self.omega, 0.0

    def resized(self, n_harmonics: int) -> ForcedParameter:
        """The same problem with another harmonic count."""
        return ForcedParameter(self.hb.resize(n_harmonics), self.name, self.omega,
                               self.x_ref, self.p_ref)

    def convert(self, u, other: ForcedParameter) -> np.ndarray:
        """Map unknowns to ``other``'s harmonic count."""
        return HarmonicBalance.pad(u, self.hb.n_dof, other.n_harmonics)


class FreeParameter(_ParameterMixin, _FreeBase):
    """Free vibration at fixed reported amplitude, continued in a system parameter.

    The physical coefficients are :math:`x = a\\psi` with :math:`a` the requested amplitude
    :math:`A` (``amplitude``, in DOF units, i.e. :math:`A/L \\cdot L` for strings) and the
    amplitude condition :math:`\\max_\\tau|\\psi_r(\\tau)| = 1`, so that every point has
    exactly the reported amplitude :math:`\\max_\\tau|q_r(\\tau)| = A` of
    :func:`~contband.analyses.amplitude.peak`. Its derivative is exact by the envelope
    theorem (:func:`~contband.analyses.amplitude.peak_gradient`); where the maximiser jumps
    (two equal maxima of :math:`|q_r|`) the condition has a kink, which Newton's method
    crosses (tested).
    """

    def __init__(self, hb: HarmonicBalance, name: str, amplitude: float, ref_dof: int,
                 omega_ref: float, p_ref: float) -> None:
        hb.system.require_continuable(name)
        super().__init__(hb, ref_dof, omega_ref, 1.0 / p_ref)
        self.name, self.amplitude, self.p_ref = name, amplitude, p_ref
        nd = hb.n_dof
        self._ref_rows = np.arange(2 * hb.n_harmonics + 1) * nd + ref_dof

    def _amplitude_condition(self, psi):
        """:math:`\\max_\\tau|\\psi_r| - 1` and its envelope-theorem gradient."""
        series = psi[self._ref_rows]
        key = series.tobytes()  # Newton asks for residual and Jacobian at the same psi
        if getattr(self, "_peak_key", None) != key:
            self._peak_key, self._peak = key, peak_gradient(series)
        value, grad_r = self._peak
        grad = np.zeros(psi.size)
        grad[self._ref_rows] = grad_r
        return value - 1.0, grad

    def residual(self, u, lam):
        """Scaled HB residual plus phase and amplitude conditions at parameter ``lam``."""
        psi, omega, xi = self._split(u)
        return self._free_residual(self.hb_at(lam), psi, omega, xi, self.amplitude)

    def jacobian(self, u, lam):
        """Exact Jacobian with :math:`\\partial R/\\partial p` from the system's derivatives."""
        psi, omega, xi = self._split(u)
        a = self.amplitude
        ev, j_u = self._free_jacobian(self.hb_at(lam), psi, omega, xi, a, self.name)
        return j_u, np.concatenate([ev.dr_dparam / a, [0.0, 0.0]])

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        psi, omega, xi = self._split(u)
        return self.amplitude * psi, omega, xi

    def resized(self, n_harmonics: int) -> FreeParameter:
        """The same problem with another harmonic count."""
        return FreeParameter(self.hb.resize(n_harmonics), self.name, self.amplitude,
                             self.ref_dof, self.omega_ref, self.p_ref)

    def convert(self, u, other: FreeParameter) -> np.ndarray:
        """Map unknowns to ``other``'s harmonic count."""
        return self.resize_unknowns(u, other.n_harmonics)


#: Below this fraction of the reference amplitude, :class:`FreeFrequency` evaluates
#: :math:`R(a\\psi)/a` from its polynomial expansion in :math:`a` (exact at :math:`a = 0`;
#: the direct quotient's :math:`a`-derivative loses digits to cancellation there).
SMALL_AMPLITUDE = 1e-4


class FreeFrequency(_ParameterMixin, _FreeBase):
    """Free vibration at fixed frequency :math:`\\omega`, continued in a system parameter.

    Unknowns :math:`u = (\\psi, a, \\xi)` with :math:`x = a\\psi`, the smooth phase and
    amplitude conditions of the backbone, and the parameter :math:`p` (e.g. the velocity)
    as continuation parameter: the curves of amplitude against velocity at constant
    frequency of [KL09] Fig. 7. The amplitude :math:`a` is signed and the residual
    :math:`R(a\\psi; p)/a` is regular at :math:`a = 0`, where it is the linear
    eigenproblem: the branch passes the linear limit (a fold in :math:`p` at the speed
    where the linear frequency equals :math:`\\omega`) as a regular point.

    Parameters
    ----------
    hb
        Discretization of the free system at the start value of the parameter.
    name
        Continued parameter.
    omega
        The fixed angular frequency.
    ref_dof
        Reference DOF of the phase and amplitude conditions.
    a_ref
        Typical amplitude (DOF units): the arclength weight of :math:`a` is :math:`1/a_{ref}`
        and it sets the sample amplitudes of the expansion near :math:`a = 0`.
    p_ref
        Typical parameter change (weight :math:`1/p_{ref}`).
    """

    def __init__(self, hb: HarmonicBalance, name: str, omega: float, ref_dof: int,
                 a_ref: float, p_ref: float) -> None:
        hb.system.require_continuable(name)
        super().__init__(hb, ref_dof, omega, 1.0 / p_ref)
        self.weights[hb.size] = 1.0 / a_ref
        self.name, self.omega, self.a_ref, self.p_ref = name, omega, a_ref, p_ref

    def _expansion(self, hb, psi, xi, jacobian: bool):
        """Coefficients :math:`c_k` of :math:`R(t\\psi) = \\sum_k c_k t^k` exact for polynomials.

        With ``jacobian`` the rows stack the coefficients of the residual and of its
        :math:`\\xi`- and parameter derivatives. Exact for a polynomial :math:`f_{nl}`.

        The HB residual of :math:`t\\psi` is a polynomial in :math:`t` of the degree of
        the nonlinearity (the AFT samples are linear in :math:`t`); it is interpolated at
        :math:`t = j\\,a_{ref}`, :math:`j = -m, \\ldots, m`.
        """
        p = hb.nonlinearity_degree
        m = max(1, (p + 1) // 2)
        j = np.arange(-m, m + 1, dtype=float)
        vander = np.vander(j, increasing=True)  # rows j^0 .. j^(2m)
        vals = []
        for jj in j:
            ev = hb.evaluate(jj * self.a_ref * psi, self.omega, xi, jacobian=jacobian,
                             parameter=self.name if jacobian else None)
            vals.append(np.concatenate([ev.residual, ev.dr_dxi, ev.dr_dparam])
                        if jacobian else ev.residual)
        c = np.linalg.solve(vander, np.array(vals))
        return c / self.a_ref ** np.arange(c.shape[0])[:, None]  # coefficients of t^k

    def _quotient(self, c, a):
        """:math:`\\sum_{k\\ge1} c_k a^{k-1}` and its :math:`a`-derivative."""
        k = np.arange(1, c.shape[0])
        value = (a ** (k - 1)) @ c[1:]
        deriv = ((k[1:] - 1) * a ** (k[1:] - 2)) @ c[2:]
        return value, deriv

    def residual(self, u, lam):
        """:math:`R(a\\psi; p)/a` plus phase and amplitude conditions, at :math:`p` = ``lam``."""
        psi, a, xi = self._split(u)
        hb = self.hb_at(lam)
        if abs(a) >= SMALL_AMPLITUDE * self.a_ref:
            r = hb.evaluate(a * psi, self.omega, xi).residual / a
        else:
            r = self._quotient(self._expansion(hb, psi, xi, False), a)[0]
        return np.concatenate([r, self._conditions(psi)])

    def jacobian(self, u, lam):
        """Exact Jacobian; :math:`\\partial(R(a\\psi)/a)/\\partial a = (J_x\\psi - R/a)/a`."""
        psi, a, xi = self._split(u)
        hb = self.hb_at(lam)
        n = hb.size
        if abs(a) >= SMALL_AMPLITUDE * self.a_ref:
            ev = hb.evaluate(a * psi, self.omega, xi, jacobian=True, parameter=self.name)
            jac_x = ev.jac_x
            col_a = (ev.jac_x @ psi - ev.residual / a) / a
            col_xi, col_p = ev.dr_dxi / a, ev.dr_dparam / a
        else:
            jac_x = hb.evaluate(a * psi, self.omega, xi, jacobian=True).jac_x
            c = self._expansion(hb, psi, xi, True)
            val, der = self._quotient(c, a)
            col_a = der[:n]
            col_xi, col_p = val[n:2 * n], val[2 * n:]
        zero = np.zeros(2)
        _, grads = self._conditions(psi, jacobian=True)
        rows = [np.concatenate([g, zero]) for g in grads]
        j_u = _augment(jac_x, [col_a, col_xi], rows)
        return j_u, np.concatenate([col_p, zero])

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        psi, a, xi = self._split(u)
        return a * psi, self.omega, xi

    def resized(self, n_harmonics: int) -> FreeFrequency:
        """The same problem with another harmonic count."""
        return FreeFrequency(self.hb.resize(n_harmonics), self.name, self.omega,
                             self.ref_dof, self.a_ref, self.p_ref)

    def convert(self, u, other: FreeFrequency) -> np.ndarray:
        """Map unknowns to ``other``'s harmonic count."""
        return self.resize_unknowns(u, other.n_harmonics)
