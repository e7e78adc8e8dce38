r"""The band in air as a state model in fluid modal coordinates (for stability).

The condensed formulations of :class:`~contband.systems.fluid.band.BandInAir` hide the
air in a per-harmonic operator :math:`Z_k(\omega)`, which is exact for periodic motion
but depends on the frequency :math:`s = k\omega`; a Floquet perturbation
:math:`e^{\lambda t}p(t)` would need it at the complex frequencies
:math:`k\omega - i\lambda`. Hill's method therefore needs a model whose states include
the fluid. With the L-orthonormal fluid modes of the ``modal`` formulation
(:math:`H\Phi = L\Phi\Theta`, pressure :math:`p = \Phi\eta`) the coupled equations
([KL09] Eq. 10 projected on :math:`\Phi`) are

.. math::

    (M + \rho_f g\,G_{st})\ddot q + C\dot q + Kq + f_{nl}(q) - g\Sigma^T\eta &= f(t), \\
    \ddot\eta + \Delta\dot\eta + \Theta\eta &= -\rho_f\Sigma\ddot q,

with :math:`\Sigma = \Phi^TS`, :math:`\Delta = \Phi^TD\Phi` (or its diagonal, as the
band chooses), the symmetry factor :math:`g` and the static residual flexibility
:math:`G_{st} = S^T(H^+ - \Phi\Theta^{-1}\Phi^T)S` of the truncated modes (an added
mass, present when the band has ``static_correction=yes`` and truncates). For a
harmonic :math:`\hat q e^{ist}` the second equation gives
:math:`\hat\eta = \rho_f s^2 A(s)^{-1}\Sigma\hat q`, :math:`A(s) = \Theta - s^2I + is\Delta`,
and the load :math:`g\Sigma^T\hat\eta - \rho_f g\,G_{st}(-s^2)\hat q` is minus the band's
:math:`Z_k\hat q = -\rho_f s^2 g\left[\Sigma^TA(s)^{-1}\Sigma + G_{st}\right]\hat q`: the HB
solution of this model restricted to :math:`q` is the ``modal`` band's, exactly.

The DOFs are the string's ``q`` (first ``n_string``) followed by the ``n_modes`` modal
coordinates ``eta``. Matrices are dense: the model is meant for a few tens of modes.
"""

from __future__ import annotations

import dataclasses
from typing import Any, final

import numpy as np

from contband._core.errors import ParameterError
from contband.systems._base import Excitation, LinearDerivative, Parameter, System
from contband.systems.fluid.band import BandInAir

#: Fluid modes of a state model built from a non-modal band when none are requested.
DEFAULT_STATE_MODES = 20


def _state_parameters() -> tuple[Parameter, ...]:
    """The band's parameters, with ``formulation`` fixed to ``modal``."""
    out = []
    for par in BandInAir.parameters:
        if par.name == "formulation":
            par = dataclasses.replace(par, default="modal", choices=("modal",),
                                      doc="fluid formulation (a state model is modal)")
        elif par.name == "n_modes":
            par = dataclasses.replace(par, default=DEFAULT_STATE_MODES)
        out.append(par)
    return tuple(out)


@final
class ModalStateBand(System):
    """Axially moving band with its air as fluid modal coordinates (see the module docstring).

    Takes the parameters of :class:`BandInAir` (``formulation`` must be ``modal``;
    ``n_modes`` defaults to :data:`DEFAULT_STATE_MODES`, ``0`` keeps all modes). Use
    :meth:`from_band` to build the state model of an existing band.
    """

    name = "band_state"
    parameters = _state_parameters()
    continuable = BandInAir.continuable

    def __init__(self, **values: Any) -> None:
        super().__init__(**values)
        #: The ``modal`` band whose fluid modes and projections are used.
        self.band = band = BandInAir(**dict(self.p))
        self.string = band.string
        self._ns = ns = band.string.n_dof
        self._nm = nm = band.modal_theta.size
        g, rho = band._sym, band._rho
        sigma = np.asarray(band._sigma, dtype=float)  # (n_modes, n_s)
        static = None if band._static is None else np.asarray(band._static, dtype=float)
        self._sigma, self._static = sigma, static
        self._theta = np.asarray(band.modal_theta, dtype=float)
        self._delta = np.asarray(band._delta, dtype=float)
        self._g, self._rho = float(g), float(rho)
        n = ns + nm
        s = band.string
        m = np.zeros((n, n))
        m[:ns, :ns] = s.mass()
        if static is not None:
            m[:ns, :ns] += rho * g * static
        m[ns:, :ns] = rho * sigma
        m[ns:, ns:] = np.eye(nm)
        c = np.zeros((n, n))
        c[:ns, :ns] = s.damping()
        c[ns:, ns:] = self._delta
        k = np.zeros((n, n))
        k[:ns, :ns] = s.stiffness()
        k[:ns, ns:] = -g * sigma.T
        k[ns:, ns:] = np.diag(self._theta)
        self._mck = (m, c, k)

    @classmethod
    def from_band(cls, band: BandInAir, n_modes: int | None = None) -> ModalStateBand:
        """The state model of ``band``.

        Parameters
        ----------
        band
            Any formulation. A ``modal`` band keeps its modes, damping projection and
            static correction (the state model is then exact for it); the others get
            ``n_modes`` modes (default :data:`DEFAULT_STATE_MODES`) with the full
            damping projection and the static correction, an approximation of the
            exact condensation that converges with ``n_modes``.
        n_modes
            Number of fluid modes (``0``: all); for a modal band, ``None`` keeps its own.
        """
        if not isinstance(band, BandInAir):
            raise ParameterError(
                f"a modal state model needs a BandInAir, got {type(band).__name__}")
        params = dict(band.p)
        if band.formulation != "modal":
            # the decomposed band's solver has no effect on a modal one (refused there)
            params.update(modal_damping="full", static_correction="yes",
                          fluid_solver=BandInAir.parameter("fluid_solver").default,
                          n_modes=DEFAULT_STATE_MODES if n_modes is None else n_modes)
        elif n_modes is not None:
            params["n_modes"] = n_modes  # checked with the parameters
            if n_modes == 0:  # all modes: nothing to correct (the same model either way)
                params["static_correction"] = "yes"
        params["formulation"] = "modal"
        known = {p.name for p in cls.parameters}
        return cls(**{k: v for k, v in params.items() if k in known})

    # -- sizes -------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """String DOFs plus fluid modal coordinates."""
        return self._ns + self._nm

    @property
    def n_string(self) -> int:
        """Number of string DOFs (the first ones)."""
        return self._ns

    @property
    def n_modes(self) -> int:
        """Number of fluid modal coordinates (the last DOFs)."""
        return self._nm

    @property
    def omega_l0(self) -> float:
        """:math:`\\omega_{l0} = \\pi c/L` of the string."""
        return self.string.omega_l0

    # -- linear part -------------------------------------------------------------------
    def mass(self) -> np.ndarray:
        """:math:`[M + \\rho_f gG_{st},\\ 0;\\ \\rho_f\\Sigma,\\ I]`."""
        return self._mck[0]

    def damping(self) -> np.ndarray:
        """:math:`[C,\\ 0;\\ 0,\\ \\Delta]` (string damping and gyroscopic; radiation)."""
        return self._mck[1]

    def stiffness(self) -> np.ndarray:
        """:math:`[K,\\ -g\\Sigma^T;\\ 0,\\ \\Theta]`."""
        return self._mck[2]

    def epmc_matrix(self) -> np.ndarray:
        """The string's mass only, as for the condensed band (EPMC acts on the structure)."""
        out = np.zeros((self.n_dof, self.n_dof))
        out[:self._ns, :self._ns] = self.string.mass()
        return out

    # -- nonlinear part (string DOFs only) -----------------------------------------------
    @property
    def tangent_pattern(self):
        """The string's pattern (its DOFs come first; the fluid is linear)."""
        return self.string.tangent_pattern

    def nonlinear_force(self, q, qd):
        """The string's geometric nonlinearity; zero on the modal coordinates."""
        out = np.zeros_like(q)
        out[:, :self._ns] = self.string.nonlinear_force(q[:, :self._ns], qd[:, :self._ns])
        return out

    def nonlinear_tangent(self, q, qd):
        """The string's tangent on its pattern."""
        return self.string.nonlinear_tangent(q[:, :self._ns], qd[:, :self._ns])

    def nonlinear_force_derivative(self, name, q, qd):
        """Through the string (Young's modulus)."""
        d = self.string.nonlinear_force_derivative(name, q[:, :self._ns], qd[:, :self._ns])
        if d is None:
            return None
        out = np.zeros_like(q)
        out[:, :self._ns] = d
        return out

    def excitation(self):
        """The string's point force, zero on the modal coordinates."""
        z = np.zeros(self._nm)
        return tuple(Excitation(e.harmonic, np.concatenate([e.cos, z]),
                                np.concatenate([e.sin, z])) for e in self.string.excitation())

    def linear_derivative(self, name: str) -> LinearDerivative:
        """String parameters act on the string blocks; ``air_density`` on the mass."""
        self.require_continuable(name)
        ns, n = self._ns, self.n_dof
        if name == "air_density":
            dm = np.zeros((n, n))
            if self._static is not None:
                dm[:ns, :ns] = self._g * self._static
            dm[ns:, :ns] = self._sigma
            return LinearDerivative(dM=dm, dMxi=np.zeros((n, n)))
        d = self.string.linear_derivative(name)

        def pad(a):
            if a is None:
                return None
            out = np.zeros((n, n))
            out[:ns, :ns] = a.toarray() if hasattr(a, "toarray") else a
            return out

        z = np.zeros(self._nm)
        exc = tuple(Excitation(e.harmonic, np.concatenate([e.cos, z]),
                               np.concatenate([e.sin, z])) for e in d.dexcitation)
        return LinearDerivative(pad(d.dM), pad(d.dC), pad(d.dK), exc, dMxi=pad(d.dM))

    # -- fluid response and lifting --------------------------------------------------------
    def fluid_response(self, s: float) -> np.ndarray:
        """:math:`\\rho_f s^2 A(s)^{-1}\\Sigma`: modal coordinates per string amplitude at ``s``.

        Solution of the fluid equation for :math:`\\hat q e^{ist}`, shape
        ``(n_modes, n_string)``, complex.
        """
        a = np.diag(self._theta - s * s) + 1j * s * self._delta
        return self._rho * s * s * np.linalg.solve(a, self._sigma.astype(complex))

    def lift(self, X: np.ndarray, omega: float) -> np.ndarray:
        """State-model coefficients of a periodic string motion.

        Parameters
        ----------
        X
            String Fourier coefficients, shape ``(2H + 1, n_string)`` with rows
            :math:`a_0, a_1, b_1, \\ldots` (the HB layout).
        omega
            Base angular frequency.

        Returns
        -------
        numpy.ndarray
            Shape ``(2H + 1, n_dof)``: ``X`` followed by the modal coordinates that the
            fluid equation gives harmonic by harmonic (zero static harmonic: :math:`\\Theta`
            is positive definite).
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self._ns or X.shape[0] % 2 != 1:
            raise ValueError(f"X must have shape (2H + 1, {self._ns}), got {X.shape}")
        h = (X.shape[0] - 1) // 2
        out = np.zeros((X.shape[0], self.n_dof))
        out[:, :self._ns] = X
        for k in range(1, h + 1):
            qk = X[2 * k - 1] - 1j * X[2 * k]  # complex amplitude a_k - i b_k
            ek = self.fluid_response(k * omega) @ qk
            out[2 * k - 1, self._ns:], out[2 * k, self._ns:] = ek.real, -ek.imag
        return out

    def restrict(self, X: np.ndarray) -> np.ndarray:
        """The string part ``X[:, :n_string]`` of state-model coefficients."""
        return np.asarray(X)[:, :self._ns]

    def linear_mode(self, mode: int):
        """The band's coupled linear mode, with the modal coordinates of the fluid equation."""
        omega, phi = self.band.linear_mode(mode)
        return omega, np.concatenate([phi, self.fluid_response(omega) @ phi])

    # -- reporting -------------------------------------------------------------------------
    def amplitude_dof(self) -> int:
        """Mid-span transverse DOF of the string."""
        return self.string.amplitude_dof()

    def span_dofs(self):
        """Transverse string DOFs."""
        return self.string.w_dofs

    def dof_scale(self) -> np.ndarray:
        """1 for the string DOFs; :math:`\\rho_f\\omega_{l0}^2|\\Sigma_j|/\\theta_j` for mode j.

        The quasi-static modal coordinate per unit string displacement at :math:`\\omega_{l0}`.

        Every scale is at least 1e-3 of the largest, so that modes that do not couple
        (:math:`\\Sigma_j = 0`, e.g. antisymmetric across the width) get a finite weight.
        """
        out = np.ones(self.n_dof)
        rho = max(self._rho, 1e-3)
        sc = rho * self.omega_l0**2 * np.linalg.norm(self._sigma, axis=1) / self._theta
        top = sc.max() if sc.size else 1.0
        out[self._ns:] = np.maximum(sc, 1e-3 * top) if top > 0 else 1.0
        return out

    def amplitude_scale(self) -> float:
        """Span L."""
        return self.string.amplitude_scale()

    def frequency_scale(self) -> float:
        """:math:`\\omega_{l0}`."""
        return self.string.frequency_scale()

    def metadata(self) -> dict[str, Any]:
        """The band's metadata plus the sizes of the state model."""
        md = super().metadata()
        md["band"] = self.band.metadata()
        md["state_model"] = {"n_string": self._ns, "n_modes": self._nm,
                             "static_correction": self._static is not None}
        return md
