r"""Geometrically nonlinear, axially moving string (band) in vacuum.

Eulerian (control-volume) description of a string travelling at speed :math:`v` between
two fixed supports, physics notes §1. Longitudinal :math:`u(x,t)` and transverse
:math:`w(x,t)` displacements at fixed spatial :math:`x \in [0, L]`:

.. math::

    m(u_{tt} + 2v u_{xt} + v^2 u_{xx}) - \partial_x[N(1 + u_x)] &= f_u, \\
    m(w_{tt} + 2v w_{xt} + v^2 w_{xx}) - \partial_x[N w_x] &= f_w,

with :math:`N = T_0 + EA\,\varepsilon` and the Green--Lagrange strain
:math:`\varepsilon = u_x + \tfrac12(u_x^2 + w_x^2)` (``strain="green_lagrange"``) or the
moderate-rotation strain :math:`\varepsilon = u_x + \tfrac12 w_x^2` (``strain="moderate"``).
The elastic forces derive from the strain energy
:math:`U = \int_0^L (T_0\varepsilon + \tfrac12 EA\,\varepsilon^2)\,dx`.

Discretisation: ``n_elements`` two-node linear elements for both fields, constant strain
per element, DOFs interleaved ``(u_1, w_1, u_2, w_2, ...)`` over the *interior* nodes.

Boundary conditions: :math:`u = w = 0` at both supports (the "simple fixed supports" of
[KL09] §4.1; the u-BC is not stated there, physics notes §8 item 6). The support nodes
carry no DOF.
"""

from __future__ import annotations

import math
from typing import Any, final

import numpy as np

from contband._core.errors import ParameterError
from contband.systems._base import Excitation, LinearDerivative, Parameter, System

_STRAINS = ("green_lagrange", "moderate")


@final
class VacuumString(System):
    r"""Axially moving string in vacuum, linear FE in :math:`u` and :math:`w` (physics notes §1).

    Semi-discrete form :math:`M\ddot q + C\dot q + Kq + f_{nl}(q) = f_{ext}(t)` with,
    per element of length :math:`h = L/n_e` and per field,

    .. math::

        M_e = \frac{mh}{6}\begin{bmatrix}2&1\\1&2\end{bmatrix},\quad
        G_e = mv\begin{bmatrix}0&1\\-1&0\end{bmatrix},\quad
        K_{v,e} = -\frac{mv^2}{h}\begin{bmatrix}1&-1\\-1&1\end{bmatrix}.

    * :math:`C = G + (c/m) M` (skew gyroscopic plus mass-proportional viscous damping,
      :math:`c` = ``damping`` per unit length).
    * :math:`K = K_T(0) + K_v`: the elastic tangent at :math:`q = 0` plus transport
      softening. Transverse: :math:`(T_0 - mv^2)/h`; longitudinal
      :math:`(T_0 + EA - mv^2)/h` for Green--Lagrange strain and
      :math:`(EA - mv^2)/h` for the moderate strain (whose energy has no
      :math:`\tfrac12 T_0 u_x^2` term).
    * :math:`f_{nl}(q) = f_{int}(q) - K_T(0)q`, the nonlinear remainder of the elastic
      force. Per element with :math:`u' = (u_2-u_1)/h`, :math:`w' = (w_2-w_1)/h`,
      :math:`b_0 = [-1, 0, 1, 0]`, :math:`b = \partial(h\varepsilon)/\partial q_e`:

      .. math::

          f_{nl,e} = EA\,(\varepsilon\, b - u' b_0)

      (the constant :math:`T_0 b_0` cancels at interior nodes). It depends on the
      parameters only through :math:`EA = E\,b\,h`.

    Velocity is the non-dimensional :math:`V = v/c`, :math:`c = \sqrt{T_0/m}`. **V is held
    fixed when the tension changes**: :math:`v = V\sqrt{T_0/m}`, so :math:`mv^2 = V^2T_0`
    and :math:`G \propto V\sqrt{mT_0}`; :meth:`linear_derivative` with respect to
    ``tension`` differentiates at fixed V, consistent with ``with_params(tension=...)``.

    Excitation: :math:`F\cos(\omega t)` on the w-DOF of the interior node nearest to
    ``force_position * L`` (ties rounded towards the larger x).
    """

    name = "string"
    parameters = (
        Parameter("length", 2.4, "m", "span L between the supports", lower=0.0,
                  open_lower=True),
        Parameter("width", 0.47, "m", "band width b (enters EA = E b h)", lower=0.0,
                  open_lower=True),
        Parameter("mass_per_length", 0.017, "kg/m", "mass per unit length m", lower=0.0,
                  open_lower=True),
        Parameter("thickness", 0.49e-3, "m", "band thickness h (enters EA = E b h)",
                  lower=0.0, open_lower=True),
        Parameter("tension", 170.0, "N", "axial pretension T0", lower=0.0, open_lower=True),
        Parameter("youngs_modulus", 1.0e9, "Pa", "Young's modulus E", lower=0.0,
                  open_lower=True),
        Parameter("velocity", 0.0, "-",
                  "non-dimensional transport speed V = v/c, c = sqrt(T0/m) (V > 1 supercritical)",
                  lower=0.0, upper=5.0),
        Parameter("damping", 0.0, "N s/m^2",
                  "viscous damping per unit length (mass-proportional C = (damping/m) M)",
                  lower=0.0),
        Parameter("force", 0.0, "N", "amplitude F of the point force F cos(omega t) on w"),
        Parameter("force_position", 0.5, "-",
                  "position x/L of the point force (moved to the nearest interior node)",
                  lower=0.0, upper=1.0, open_lower=True, open_upper=True),
        Parameter("n_elements", 12, "-", "number of two-node elements (n_dof = 2 (n - 1))",
                  lower=2, upper=100_000, kind="int"),
        Parameter("strain", "green_lagrange", "-", "strain measure", kind="choice",
                  choices=_STRAINS),
    )
    continuable = ("velocity", "tension", "force", "damping", "youngs_modulus")

    def __init__(self, **values: Any) -> None:
        super().__init__(**values)
        p = self.p
        ne = p["n_elements"]
        self._ne = ne
        self._nn = ne - 1  # interior nodes
        self._h = p["length"] / ne
        self._ea = p["youngs_modulus"] * p["width"] * p["thickness"]
        self._c = math.sqrt(p["tension"] / p["mass_per_length"])
        self._gl = p["strain"] == "green_lagrange"
        self._force_node = self._nearest_node(p["force_position"])  # interior index
        self._mid_node = self._nearest_node(0.5)

        # Unit (per-field) assembled 1-D operators on the interior nodes.
        n = self._nn
        self._lap = (2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)) / self._h
        self._mass1 = self._h / 6.0 * (4.0 * np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1))
        self._skew1 = np.eye(n, k=1) - np.eye(n, k=-1)

        # Tangent pattern: 2x2 blocks, diagonal, upper, lower (in this order).
        j = np.arange(n)
        a, b = np.divmod(np.arange(4), 2)  # local (row, col) component in a 2x2 block
        rd = (2 * j[:, None] + a).ravel()
        cd = (2 * j[:, None] + b).ravel()
        ju = j[:-1]
        ru = (2 * ju[:, None] + a).ravel()
        cu = (2 * (ju[:, None] + 1) + b).ravel()
        self._pattern = (np.concatenate([rd, ru, cu]), np.concatenate([cd, cu, ru]))
        for arr in self._pattern:
            arr.setflags(write=False)
        self._nnz = len(self._pattern[0])

        self._M = self._field_matrix(self._mass1, self._mass1) * p["mass_per_length"]
        self._C = self._gyroscopic() + p["damping"] / p["mass_per_length"] * self._M
        self._K = self._linear_stiffness()

    # -- helpers ---------------------------------------------------------------------------
    def _nearest_node(self, position: float) -> int:
        """Interior index (0-based) of the node nearest ``position * L``; ties go right."""
        return int(math.floor(position * self.p["n_elements"] + 0.5)) - 1

    def _check(self) -> None:
        ne = self.p["n_elements"]
        k = int(math.floor(self.p["force_position"] * ne + 0.5))
        if not 1 <= k <= ne - 1:
            raise ParameterError(
                f"force_position = {self.p['force_position']} maps to a support node "
                f"(node {k} of 0..{ne}); with n_elements = {ne} it must lie in "
                f"[{0.5 / ne:g}, {(ne - 0.5) / ne:g})"
            )

    def memory_estimate(self) -> tuple[float, str]:
        """Dense operators: three ``n`` and four ``2n`` square float arrays (``n`` interior nodes).

        Measured with ``ru_maxrss``: 21 MiB at ``n_elements = 400`` (estimate 23 MiB).
        """
        nn = self.p["n_elements"] - 1
        return 8.0 * (3 * nn**2 + 4 * (2 * nn) ** 2), f"n_elements = {nn + 1}: dense " \
            f"matrices of {2 * nn} DOFs"

    def _field_matrix(self, au: np.ndarray, aw: np.ndarray) -> np.ndarray:
        """Interleave per-field matrices (u block ``au``, w block ``aw``)."""
        n = self._nn
        out = np.zeros((2 * n, 2 * n))
        out[0::2, 0::2] = au
        out[1::2, 1::2] = aw
        return out

    def _gyroscopic(self) -> np.ndarray:
        m = self.p["mass_per_length"]
        return self._field_matrix(self._skew1, self._skew1) * (m * self.transport_speed)

    def _linear_stiffness(self) -> np.ndarray:
        p = self.p
        t0, vv = p["tension"], p["velocity"]
        mv2 = vv * vv * t0  # m v^2 = V^2 T0
        ku = (t0 if self._gl else 0.0) + self._ea - mv2
        kw = t0 - mv2
        return self._field_matrix(ku * self._lap, kw * self._lap)

    def _slopes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element slopes :math:`u', w'`, shape ``(n_time, n_elements)`` each."""
        q = np.asarray(q, dtype=float)
        nt = q.shape[0]
        qf = np.zeros((nt, self._ne + 1, 2))
        qf[:, 1:-1, :] = q.reshape(nt, self._nn, 2)
        d = (qf[:, 1:, :] - qf[:, :-1, :]) * (1.0 / self._h)
        return d[..., 0], d[..., 1]

    # -- derived quantities -------------------------------------------------------------------
    @property
    def wave_speed(self) -> float:
        r"""Transverse wave speed :math:`c = \sqrt{T_0/m}` (m/s), also the critical speed."""
        return self._c

    @property
    def transport_speed(self) -> float:
        """Dimensional transport speed :math:`v = Vc` (m/s)."""
        return self.p["velocity"] * self._c

    @property
    def axial_stiffness(self) -> float:
        r""":math:`EA = E\,b\,h` (N)."""
        return self._ea

    @property
    def omega_l0(self) -> float:
        r"""Fundamental of the stationary linear string :math:`\omega_{l0} = \pi c/L` (rad/s).

        ``omega / omega_l0`` is the paper's :math:`F = f\,2L\sqrt{m/T_0}`.
        """
        return math.pi * self._c / self.p["length"]

    @property
    def element_length(self) -> float:
        """:math:`h = L/n_e` (m)."""
        return self._h

    @property
    def node_x(self) -> np.ndarray:
        """Positions of the interior nodes (m), shape ``(n_elements - 1,)``."""
        return self._h * np.arange(1, self._ne)

    @property
    def node_x_all(self) -> np.ndarray:
        """Positions of all nodes including the supports (m), shape ``(n_elements + 1,)``."""
        return self._h * np.arange(self._ne + 1)

    @property
    def u_dofs(self) -> np.ndarray:
        """Indices of the longitudinal DOFs (interior nodes in order)."""
        return np.arange(0, self.n_dof, 2)

    @property
    def w_dofs(self) -> np.ndarray:
        """Indices of the transverse DOFs (interior nodes in order)."""
        return np.arange(1, self.n_dof, 2)

    @property
    def mid_span_dof(self) -> int:
        """w-DOF of the node nearest mid-span (exactly at L/2 for even ``n_elements``)."""
        return 2 * self._mid_node + 1

    @property
    def force_dof(self) -> int:
        """w-DOF that carries the point force."""
        return 2 * self._force_node + 1

    def transverse(self, q: np.ndarray) -> np.ndarray:
        """:math:`w` at all nodes including the supports, shape ``(..., n_elements + 1)``."""
        return self._field(q, 1)

    def longitudinal(self, q: np.ndarray) -> np.ndarray:
        """:math:`u` at all nodes including the supports, shape ``(..., n_elements + 1)``."""
        return self._field(q, 0)

    def _field(self, q: np.ndarray, comp: int) -> np.ndarray:
        q = np.asarray(q)
        if q.shape[-1] != self.n_dof:
            raise ValueError(f"last axis must have length n_dof = {self.n_dof}, got {q.shape}")
        out = np.zeros((*q.shape[:-1], self._ne + 1), dtype=q.dtype)
        out[..., 1:-1] = q[..., comp::2]
        return out

    # -- System contract ----------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """:math:`2(n_e - 1)`: u and w at every interior node."""
        return 2 * self._nn

    def mass(self) -> np.ndarray:
        """Consistent mass :math:`M` (same for u and w)."""
        return self._M.copy()

    def damping(self) -> np.ndarray:
        """:math:`C = G + (c/m)M`, skew gyroscopic :math:`G` plus viscous damping."""
        return self._C.copy()

    def stiffness(self) -> np.ndarray:
        """Linear stiffness :math:`K = K_T(0) + K_v` (transverse part :math:`T_0(1-V^2)/h`)."""
        return self._K.copy()

    @property
    def tangent_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Block-tridiagonal pattern of 2x2 node blocks.

        Order: all diagonal blocks, then the upper off-diagonal blocks (node j, j+1), then
        the lower ones (j+1, j); within a block row-major ``(u,u), (u,w), (w,u), (w,w)``.
        ``nnz = 4 (3 n_nodes - 2)`` with ``n_nodes = n_elements - 1``.
        """
        return self._pattern

    def nonlinear_force(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        r""":math:`f_{nl}(q) = f_{int}(q) - K_T(0)q`, vectorised over time and elements.

        Per element the force is :math:`[-g_u, -g_w, g_u, g_w]` with
        :math:`g_u = EA(\tfrac12(u'^2 + w'^2) + \varepsilon u')`,
        :math:`g_w = EA\,\varepsilon w'` (Green--Lagrange) or
        :math:`g_u = \tfrac12 EA\,w'^2`, :math:`g_w = EA\,\varepsilon w'` (moderate);
        node ``n`` receives :math:`g_{n-1} - g_n`.
        """
        up, wp = self._slopes(q)
        ea = self._ea
        if self._gl:
            e2 = 0.5 * (up * up + wp * wp)
            eps = up + e2
            gu = ea * (e2 + eps * up)
        else:
            e2 = 0.5 * wp * wp
            eps = up + e2
            gu = ea * e2
        gw = ea * eps * wp
        g = np.stack((gu, gw), axis=-1)  # (n_time, n_elements, 2)
        f = g[:, :-1, :] - g[:, 1:, :]
        return f.reshape(q.shape[0], self.n_dof)

    def nonlinear_tangent(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, None]:
        r""":math:`K_T(q) - K_T(0)` on :attr:`tangent_pattern`, vectorised.

        Element tangent :math:`\begin{bmatrix}B&-B\\-B&B\end{bmatrix}` with the symmetric
        2x2 block

        .. math::

            B = \frac{EA}{h}\left(\begin{bmatrix}\beta^2 - 1 & \beta w'\\
            \beta w' & w'^2\end{bmatrix} + \varepsilon
            \begin{bmatrix}p & 0\\ 0 & 1\end{bmatrix}\right),

        :math:`\beta = 1 + u'`, :math:`p = 1` (Green--Lagrange) or :math:`\beta = 1`,
        :math:`p = 0` (moderate).
        """
        up, wp = self._slopes(q)
        s = self._ea / self._h
        nt = up.shape[0]
        blk = np.empty((nt, self._ne, 4))
        if self._gl:
            eps = up + 0.5 * (up * up + wp * wp)
            blk[..., 0] = s * (up * (2.0 + up) + eps)
            blk[..., 1] = s * (1.0 + up) * wp
        else:
            eps = up + 0.5 * wp * wp
            blk[..., 0] = 0.0
            blk[..., 1] = s * wp
        blk[..., 2] = blk[..., 1]
        blk[..., 3] = s * (wp * wp + eps)
        out = np.empty((nt, self._nnz))
        nd = 4 * self._nn
        out[:, :nd] = (blk[:, :-1, :] + blk[:, 1:, :]).reshape(nt, nd)
        off = -blk[:, 1:-1, :].reshape(nt, nd - 4)
        out[:, nd:2 * nd - 4] = off
        out[:, 2 * nd - 4:] = off  # B symmetric: lower block = transpose = same values
        return out, None

    def excitation(self) -> tuple[Excitation, ...]:
        r""":math:`F\cos\tau` on :attr:`force_dof` (none when ``force == 0``)."""
        if self.p["force"] == 0.0:
            return ()
        f = np.zeros(self.n_dof)
        f[self.force_dof] = self.p["force"]
        return (Excitation(1, f),)

    def grid_scale_fraction(self, phi: np.ndarray) -> float:
        r"""Share of the transverse energy of a shape at grid-scale wavenumbers.

        The nodal :math:`w` of ``phi`` (complex) is expanded in the mesh's discrete sines
        :math:`\sin(j\pi x/L)`, :math:`j = 1 \dots n_e - 1` (DST-I, orthogonal); the share of
        :math:`\sum_j |c_j|^2` with :math:`j > n_e/2` is returned. Resolved modes of the
        continuum have almost none (mode 1: < 1e-3 on 12 elements at any speed); the
        spurious modes of the FE string (at V = 1, or its supercritical flutter modes) sit
        near the grid scale with about one half.
        """
        from scipy.fft import dst

        w = np.asarray(phi)[..., self.w_dofs]
        c = np.abs(dst(w.real, type=1)) ** 2 + np.abs(dst(w.imag, type=1)) ** 2
        total = float(c.sum())
        if total == 0.0:
            return 0.0
        j = np.arange(1, self._nn + 1)
        return float(c[j > self._ne / 2].sum() / total)

    def linear_mode(self, mode: int):
        """Physical transverse mode ``mode`` at any speed (see ``systems.linear.string_mode``).

        Refuses the critical speed V = 1 (every linear frequency is 0), follows the mode in
        V above it (the FE string has spurious supercritical flutter modes) and refuses
        grid-scale FE modes, each with a one-line :class:`NoSolutionError`.
        """
        from contband.systems.linear import string_mode

        return string_mode(self, mode)

    def amplitude_dof(self) -> int:
        """The mid-span w-DOF :attr:`mid_span_dof`."""
        return self.mid_span_dof

    def span_dofs(self) -> np.ndarray:
        """All transverse DOFs (for the amplitude "maximum over the span")."""
        return self.w_dofs

    def amplitude_scale(self) -> float:
        """The span L: amplitudes are reported as A/L."""
        return float(self.p["length"])

    def frequency_scale(self) -> float:
        """:math:`\\omega_{l0}`: frequencies are reported as :math:`F = \\omega/\\omega_{l0}`."""
        return self.omega_l0

    # -- parameter derivatives ----------------------------------------------------------------
    def linear_derivative(self, name: str) -> LinearDerivative:
        r"""Exact derivatives of :math:`M, C, K, f_{ext}`.

        * ``velocity`` :math:`V`: :math:`\partial G/\partial V = mc\,S`,
          :math:`\partial K/\partial V = -2VT_0\,\Lambda` (per field).
        * ``tension`` at fixed V: :math:`\partial G/\partial T_0 = G/(2T_0)`,
          :math:`\partial K/\partial T_0 = (1 - V^2)\Lambda` on w and on u
          (Green--Lagrange) or :math:`-V^2\Lambda` on u (moderate).
        * ``damping``: :math:`\partial C = M/m`.
        * ``youngs_modulus``: :math:`\partial K = b h\,\Lambda` on u.
        * ``force``: unit load on :attr:`force_dof`.

        Here :math:`S` is the assembled skew operator and :math:`\Lambda` the assembled
        :math:`[[1,-1],[-1,1]]/h` operator.
        """
        self.require_continuable(name)
        p = self.p
        zero = np.zeros_like(self._lap)
        if name == "velocity":
            m = p["mass_per_length"]
            dg = self._field_matrix(self._skew1, self._skew1) * (m * self._c)
            dk = -2.0 * p["velocity"] * p["tension"] * self._lap
            return LinearDerivative(dC=dg, dK=self._field_matrix(dk, dk))
        if name == "tension":
            dc = self._gyroscopic() / (2.0 * p["tension"])
            v2 = p["velocity"] ** 2
            kw = (1.0 - v2) * self._lap
            ku = (1.0 - v2 if self._gl else -v2) * self._lap
            return LinearDerivative(dC=dc, dK=self._field_matrix(ku, kw))
        if name == "damping":
            return LinearDerivative(dC=self._M / p["mass_per_length"])
        if name == "youngs_modulus":
            dk = p["width"] * p["thickness"] * self._lap
            return LinearDerivative(dK=self._field_matrix(dk, zero))
        if name == "force":
            f = np.zeros(self.n_dof)
            f[self.force_dof] = 1.0
            return LinearDerivative(dexcitation=(Excitation(1, f),))
        raise AssertionError(name)  # pragma: no cover - guarded by require_continuable

    def nonlinear_force_derivative(
        self, name: str, q: np.ndarray, qd: np.ndarray
    ) -> np.ndarray | None:
        r""":math:`\partial f_{nl}/\partial E = f_{nl}/E` (f_nl is linear in EA); else None."""
        if name == "youngs_modulus":
            return self.nonlinear_force(q, qd) / self.p["youngs_modulus"]
        return None

    def metadata(self) -> dict[str, Any]:
        """Base metadata plus derived quantities, BCs, discretisation and strain measure."""
        md = super().metadata()
        md.update(
            axial_stiffness=self._ea,
            ea_over_t0=self._ea / self.p["tension"],
            wave_speed=self._c,
            transport_speed=self.transport_speed,
            omega_l0=self.omega_l0,
            element_length=self._h,
            boundary_conditions="u = w = 0 at x = 0 and x = L (support nodes carry no DOF)",
            discretization="2-node linear elements in u and w, consistent mass, "
                           "DOFs (u1, w1, u2, w2, ...) at interior nodes",
            strain_measure=("green_lagrange: u_x + (u_x^2 + w_x^2)/2" if self._gl
                            else "moderate: u_x + w_x^2/2"),
            velocity_convention="V = v/c held fixed when tension changes",
            force_dof=self.force_dof,
            force_x=float(self.node_x[self._force_node]),
            amplitude_dof=self.amplitude_dof(),
        )
        return md
