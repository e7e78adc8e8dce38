r"""Kirchhoff--Carrier moving string in a sine (Galerkin) basis: an independent discretization.

The Kirchhoff--Carrier reduction of the moving string (physics notes §1) neglects the
longitudinal inertia and averages the tension over the span:

.. math::

    m(w_{tt} + 2v w_{xt} + v^2 w_{xx}) - \Big[T_0 + \frac{EA}{2L}\int_0^L w_x^2\,dx\Big]
    w_{xx} = f_w, \qquad w(0) = w(L) = 0 .

It is the limit of the u--w string of :mod:`~contband.systems.string.vacuum` for
:math:`c_L/c = \sqrt{(T_0 + EA)/T_0} \to \infty` (36.8 for the paper's band), and uses
neither its finite elements nor its longitudinal field, so it checks the FE string
independently. Galerkin with :math:`w = \sum_{k=1}^{N} a_k \sin(k\pi x/L)`:

.. math::

    M = \tfrac{mL}{2}I,\quad
    G_{kj} = 2mv\,\frac{jk\,(1 - (-1)^{k+j})}{k^2 - j^2}\ (k \ne j),\quad
    K = (T_0 - mv^2)\frac{\pi^2}{2L}\,\mathrm{diag}(k^2),

    f_{nl,k} = \beta\,\Big(\sum_j j^2a_j^2\Big)\,k^2 a_k,\qquad \beta = \frac{EA\,\pi^4}{8L^3}.

The low modes converge fast to :math:`n|1-V^2|` (at V = 1.4 with 31 modes mode 1 is
3e-5 and mode 3 1e-3 high, against 3e-3 and 3e-2 for 48 linear elements), so the
commensurate spectrum is detuned far less than by the FE grid dispersion. Above V = 1 the
truncated basis also has flutter pairs, in its highest modes (grid scale of the basis).

DOFs: the values :math:`w_i = w(x_i)` at the ``n_modes`` interior points
:math:`x_i = iL/(N+1)` (a change of basis by the orthogonal DST-I, :math:`w = Ta`,
:math:`T_{ik} = \sin(k\pi x_i/L)`, :math:`T^{-1} = \tfrac{2}{N+1}T`), so that the
mid-span deflection is a DOF for odd ``n_modes`` and amplitudes mean the same as for the FE
string.
"""

from __future__ import annotations

import math
from typing import Any, final

import numpy as np

from contband._core.errors import ParameterError
from contband.systems._base import Excitation, LinearDerivative, Parameter, System
from contband.systems.string.vacuum import VacuumString

_SHARED = ("length", "width", "mass_per_length", "thickness", "tension", "youngs_modulus",
           "velocity", "damping", "force", "force_position")


@final
class KirchhoffString(System):
    r"""Kirchhoff--Carrier axially moving string, sine Galerkin basis (module docstring).

    Same physical parameters as :class:`VacuumString` (``n_modes`` sine modes instead of
    elements). Point force :math:`F\cos\omega t` at ``force_position``, Galerkin-consistent
    (:math:`f_k = F\sin(k\pi x_F/L)`); viscous damping :math:`c\,w_t`.
    """

    name = "kirchhoff"
    parameters = tuple(p for p in VacuumString.parameters if p.name in _SHARED) + (
        Parameter("n_modes", 15, "-", "sine modes N (odd: mid-span is a DOF)", lower=1,
                  upper=2000, kind="int"),
    )
    continuable = ("velocity", "force", "damping", "youngs_modulus")

    def __init__(self, **values: Any) -> None:
        super().__init__(**values)
        p = self.p
        n = p["n_modes"]
        self._n = n
        length, m = p["length"], p["mass_per_length"]
        self._c = math.sqrt(p["tension"] / m)
        self._ea = p["youngs_modulus"] * p["width"] * p["thickness"]
        k = np.arange(1, n + 1, dtype=float)
        self._k2 = k * k
        x = length * np.arange(1, n + 1) / (n + 1)
        self._x = x
        t = np.sin(np.outer(x, k) * math.pi / length)  # w = T a
        self._tinv = 2.0 / (n + 1) * t  # a = T^{-1} w (DST-I is its own inverse up to 2/(N+1))
        kk, jj = np.meshgrid(k, k, indexing="ij")
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(kk != jj, jj * kk * (1.0 - (-1.0) ** (kk + jj)) / (kk**2 - jj**2), 0.0)
        self._g1 = g  # G = 2 m v g
        self._beta = self._ea * math.pi**4 / (8.0 * length**3)
        self._kmodal = math.pi**2 / (2.0 * length) * np.diag(self._k2)
        self._D = self._nodal(np.diag(self._k2))  # T^{-T} diag(k^2) T^{-1}
        vel = p["velocity"]
        self._mm = 0.5 * m * length * np.eye(n)
        self._M = self._nodal(self._mm)
        self._C = self._nodal(2.0 * m * vel * self._c * g + p["damping"] / m * self._mm)
        self._K = self._nodal((p["tension"] - vel * vel * p["tension"]) * self._kmodal)
        mid = int(np.argmin(np.abs(x - 0.5 * length)))
        self._mid = mid

    def _nodal(self, a: np.ndarray) -> np.ndarray:
        return self._tinv.T @ a @ self._tinv

    def _check(self) -> None:
        if self.p["n_modes"] < 1:
            raise ParameterError("n_modes must be >= 1")

    # -- derived quantities ---------------------------------------------------------------
    @property
    def omega_l0(self) -> float:
        r""":math:`\omega_{l0} = \pi c/L` (rad/s)."""
        return math.pi * self._c / self.p["length"]

    @property
    def node_x(self) -> np.ndarray:
        """Positions of the DOFs (m)."""
        return self._x

    @property
    def w_dofs(self) -> np.ndarray:
        """All DOFs are transverse."""
        return np.arange(self._n)

    def modal(self, q: np.ndarray) -> np.ndarray:
        """Sine coefficients :math:`a = T^{-1}w` of nodal values (last axis)."""
        return np.asarray(q) @ self._tinv.T

    def grid_scale_fraction(self, phi: np.ndarray) -> float:
        """Share of :math:`\\sum|a_k|^2` in the upper half of the sine modes (k > N/2)."""
        a = self.modal(np.asarray(phi))
        c = np.abs(a) ** 2
        total = float(c.sum())
        k = np.arange(1, self._n + 1)
        return 0.0 if total == 0.0 else float(c[k > self._n / 2].sum() / total)

    # -- System contract ------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """``n_modes``."""
        return self._n

    def mass(self) -> np.ndarray:
        """:math:`T^{-T}(mL/2)T^{-1}`."""
        return self._M.copy()

    def damping(self) -> np.ndarray:
        """Gyroscopic :math:`2mv\\,g` plus viscous damping, nodal."""
        return self._C.copy()

    def stiffness(self) -> np.ndarray:
        """:math:`(T_0 - mv^2)(\\pi^2/2L)\\,\\mathrm{diag}(k^2)`, nodal."""
        return self._K.copy()

    def nonlinear_force(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Kirchhoff tension force, vectorised over time samples."""
        a = q @ self._tinv.T
        s = (a * a) @ self._k2
        return (self._beta * s[:, None] * (a * self._k2)) @ self._tinv

    def nonlinear_tangent(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, None]:
        """Dense tangent :math:`\\beta[2uu^T + sD]`, :math:`u = T^{-T}(k^2a)`."""
        a = q @ self._tinv.T
        s = (a * a) @ self._k2
        u = (a * self._k2) @ self._tinv
        jac = 2.0 * u[:, :, None] * u[:, None, :] + s[:, None, None] * self._D[None]
        return (self._beta * jac).reshape(q.shape[0], -1), None

    def excitation(self) -> tuple[Excitation, ...]:
        r""":math:`F\cos\tau` at ``force_position`` (Galerkin-consistent)."""
        if self.p["force"] == 0.0:
            return ()
        return (Excitation(1, self.p["force"] * self._unit_force()),)

    def _unit_force(self) -> np.ndarray:
        k = np.arange(1, self._n + 1)
        fm = np.sin(k * math.pi * self.p["force_position"])
        return self._tinv.T @ fm

    def amplitude_dof(self) -> int:
        """The DOF at (or nearest to) mid-span."""
        return self._mid

    def span_dofs(self) -> np.ndarray:
        """All DOFs."""
        return np.arange(self._n)

    def amplitude_scale(self) -> float:
        """The span L."""
        return float(self.p["length"])

    def frequency_scale(self) -> float:
        """:math:`\\omega_{l0}`."""
        return self.omega_l0

    def linear_mode(self, mode: int):
        """Physical mode ``mode`` at any speed (``systems.linear.string_mode``)."""
        from contband.systems.linear import string_mode

        return string_mode(self, mode)

    # -- parameter derivatives --------------------------------------------------------------
    def linear_derivative(self, name: str) -> LinearDerivative:
        """Exact derivatives of :math:`M, C, K, f_{ext}`."""
        self.require_continuable(name)
        p = self.p
        if name == "velocity":
            dc = self._nodal(2.0 * p["mass_per_length"] * self._c * self._g1)
            dk = self._nodal(-2.0 * p["velocity"] * p["tension"] * self._kmodal)
            return LinearDerivative(dC=dc, dK=dk)
        if name == "damping":
            return LinearDerivative(dC=self._M / p["mass_per_length"])
        if name == "youngs_modulus":
            return LinearDerivative()
        if name == "force":
            return LinearDerivative(dexcitation=(Excitation(1, self._unit_force()),))
        raise AssertionError(name)  # pragma: no cover

    def nonlinear_force_derivative(self, name, q, qd):
        """:math:`\\partial f_{nl}/\\partial E = f_{nl}/E`; else None."""
        if name == "youngs_modulus":
            return self.nonlinear_force(q, qd) / self.p["youngs_modulus"]
        return None

    def metadata(self) -> dict[str, Any]:
        """Base metadata plus the discretization."""
        md = super().metadata()
        md.update(axial_stiffness=self._ea, omega_l0=self.omega_l0,
                  discretization="Kirchhoff-Carrier, sine Galerkin, nodal DST-I values",
                  amplitude_dof=self._mid)
        return md
