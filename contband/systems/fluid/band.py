r"""The axially moving band in air ([KL09] §2--3): string + 3-D acoustic fluid.

The structure is :class:`~contband.systems.string.vacuum.VacuumString`; the air is the
linear acoustic FE model of :mod:`contband.systems.fluid.acoustic` ([KL09] Eqs. 1--9):

.. math::

    M\ddot q + C\dot q + Kq + f_{nl}(q) = f(t) + S^T p, \qquad
    L\ddot p + D\dot p + Hp = -\rho_f S \ddot q .

Three formulations of the same model ([KL09] Table 1), chosen by ``formulation``:

``full``
    Pressures are DOFs beside the string's, [KL09] Eq. 10:
    :math:`[M\ 0;\ \rho_f S\ L]`, :math:`[C\ 0;\ 0\ D]`, :math:`[K\ {-S^T};\ 0\ H]` as sparse
    matrices; the HB Jacobian is sparse. The static harmonic of a closed box leaves the
    mean pressure free (constant null space of :math:`H`); it is fixed at one node by a
    static-harmonic operator, which is exact because :math:`S^T 1 = 0` (a uniform
    pressure loads both faces of the band equally).
``decomposed``
    The fluid is condensed exactly per harmonic ([KL09] §3.1, corrected per harmonic,
    physics notes §6): with :math:`s = k\omega` and :math:`\hat Z(s) = H - s^2L + isD`,

    .. math:: Z_k(\omega) = -\rho_f s^2\, S^T \hat Z(s)^{-1} S, \qquad
              \frac{\partial Z_k}{\partial\omega}
              = -\rho_f k\left[2s\,G - s^2 Y^T(-2sL + iD)Y\right],

    :math:`Y = \hat Z^{-1}S`, :math:`G = S^TY` (:math:`\hat Z` is complex symmetric).
    One sparse LU of :math:`\hat Z(s)` per harmonic and frequency (cached).
``modal``
    Fluid modes :math:`H\phi = \theta L\phi`, :math:`\Phi^TL\Phi = I` ([KL09] Eqs. 23--24):
    :math:`G(s) = \Sigma^T(\Theta - s^2 I + is\Delta)^{-1}\Sigma`, :math:`\Sigma = \Phi^TS`,
    with the projected damping :math:`\Delta = \Phi^TD\Phi` in full (default; exact with
    all modes) or its diagonal (the paper's approximation, ``modal_damping=diagonal``).
    For truncated mode sets the static residual flexibility
    :math:`S^T(H^+ - \Phi\Theta^{-1}\Phi^T)S` is added (``static_correction=yes``).

Defaults for what [KL09] leaves open (physics notes §4, §8): air density 1.2 kg/m³,
sound speed 343 m/s, a box 0.5 m beyond the supports and edges and 1 m above and below
the band, rigid outer walls unless ``radiation`` names faces with the radiation
condition :math:`\partial p/\partial n = -\dot p/c` ([KL09] Eq. 4).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, final

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core import scope, threads
from contband._core.errors import ParameterError
from contband._core.linalg import solve_symmetric
from contband.systems._base import Excitation, LinearDerivative, System
from contband.systems.fluid.domain import (
    FLUID_PARAMETERS,
    class_coordinates,
    condensation_basis,
    fluid_domain,
    fluid_modes,
    inapplicable,
    modal_basis,
    unit_added_mass,
)
from contband.systems.fluid.domain import GRADED as GRADED  # the old path
from contband.systems.fluid.domain import RADIATION as RADIATION  # the old path
from contband.systems.fluid.domain import coupling_class_basis as coupling_class_basis
from contband.systems.fluid.domain import fluid_size as fluid_size  # the old path
from contband.systems.fluid.domain import lu_nonzeros as lu_nonzeros  # the old path
from contband.systems.string.vacuum import VacuumString

#: The old names of the cached fluid of one geometry (the paper's sections and the
#: benchmarks clear and call them).
_fluid, _modes, _basis, _modal_basis = fluid_domain, fluid_modes, condensation_basis, modal_basis

_FLUID_NAMES = tuple(p.name for p in FLUID_PARAMETERS)


@final
class BandInAir(System):
    """Axially moving band coupled to a 3-D acoustic air domain ([KL09]).

    All :class:`VacuumString` parameters plus the fluid parameters of
    :data:`~contband.systems.fluid.domain.FLUID_PARAMETERS`. See the module docstring for
    the three formulations; they describe the same model and agree to solver precision
    (tests).
    """

    name = "band"
    parameters = VacuumString.parameters + FLUID_PARAMETERS
    continuable = ("velocity", "tension", "force", "damping", "youngs_modulus",
                   "air_density")

    def __init__(self, **values: Any) -> None:
        super().__init__(**values)
        sp_ = {k: v for k, v in self.p.items() if k not in _FLUID_NAMES}
        self.string = VacuumString(**sp_)
        p = self.p
        self._key = (p["length"], p["width"], p["n_elements"], p["x_margin"], p["y_margin"],
                     p["z_extent"], p["mesh_level"], p["grading"], p["half_model"] == "yes",
                     p["sound_speed"], p["radiation"], p["slit_edges"], p["fluid_mesh"])
        self.mesh, self.fluid = fluid_domain(*self._key)
        if why := inapplicable(p, self.n_fluid):  # what needs the mesh's size
            raise ParameterError(why)
        s = self.string
        # fluid nodes of the string's interior transverse DOFs; a half model carries half
        # of the band: loads and added masses double (symmetry factor)
        cols = self.fluid.string_nodes - 1
        self._sym = self.mesh.symmetry_factor
        self._S = self.fluid.coupling(s.w_dofs[cols], s.n_dof)  # (n_fluid, n_s)
        self._wcols = s.w_dofs[cols]
        self._S_w = self.fluid.S.toarray().astype(complex)  # (n_fluid, n_w), dense RHS
        # what the condensed operator depends on besides s (its cache, per run: scope)
        self._cache_key = ("condensed", self._key, s.n_dof, tuple(self._wcols.tolist()),
                           p["formulation"], p["fluid_solver"], p["n_modes"],
                           p["modal_damping"], p["static_correction"])
        self._n_s = s.n_dof
        self._rho = float(p["air_density"])
        self._form = p["formulation"]
        if self._form == "modal":
            self._setup_modal()

    # -- memory ----------------------------------------------------------------------------
    def memory_estimate(self) -> tuple[float, str]:
        """Mesh, assembly, coupling columns, one LU of the fluid; the modal formulation's eigh.

        Measured (``tracemalloc``): 300 MiB at ``mesh_level = 3`` (66 360 fluid DOFs),
        about 4.5 KiB per fluid DOF; 6 KiB are counted. With all fluid modes
        (``formulation = modal``, ``n_modes = 0``) the dense generalized eigenproblem of
        the loaded symmetry class (a quarter of the DOFs) adds five square arrays.
        """
        n_f = fluid_size(self.p)
        # every analysis (modes, backbone, response) factorizes Z-hat at least once: a
        # model that no analysis can use is refused here, before the mesh is built
        need = 6144.0 * n_f + 16.0 * n_f * (self.p["n_elements"] - 1) + 24.0 * lu_nonzeros(n_f)
        if self.p["formulation"] == "modal":
            if self.p["n_modes"] == 0:
                need += 5 * 8.0 * (n_f / 4.0) ** 2
            else:  # sparse shift-invert modes and the static correction (real LU)
                need += 12.0 * lu_nonzeros(n_f) + 8.0 * n_f * (self.p["n_modes"] + 1) * 3
        return need, (f"mesh_level = {self.p['mesh_level']}: about {n_f} fluid DOFs and the "
                      "sparse LU of the fluid matrix")

    def analysis_memory(self, n_harmonics: int) -> tuple[float, str]:
        r"""The complex sparse LU of :math:`\hat Z` (linear start, condensation) dominates.

        Its fill is modelled as :func:`~contband.systems.fluid.domain.lu_nonzeros`; ``full``
        factorizes one fluid block per harmonic (:class:`~contband._core.linalg.BlockSchur`).
        """
        n_f = fluid_size(self.p)
        need = 24.0 * lu_nonzeros(n_f)
        if self._form == "full":
            need += (2 * int(n_harmonics) + 1) * 12.0 * lu_nonzeros(n_f)
        string, _ = self.string.analysis_memory(n_harmonics)
        return need + string, (f"mesh_level = {self.p['mesh_level']}: {self.n_fluid} fluid "
                               f"DOFs, {n_harmonics} harmonics")
    def _check(self) -> None:
        g = self.p["grading"]
        if 0.0 < g < 1.0:
            raise ParameterError(f"grading must be 0 (the mesh family's own) or >= 1, got {g}")
        if why := inapplicable(self.p):  # a parameter without effect, before the mesh
            raise ParameterError(why)

    # -- sizes ---------------------------------------------------------------------------
    @property
    def formulation(self) -> str:
        """``full``, ``decomposed`` or ``modal``."""
        return self._form

    @property
    def n_fluid(self) -> int:
        """Fluid pressure DOFs of the mesh."""
        return self.fluid.n_fluid

    @property
    def n_dof(self) -> int:
        """String DOFs, plus the pressures in the ``full`` formulation."""
        return self._n_s + (self.n_fluid if self._form == "full" else 0)

    # -- linear part -----------------------------------------------------------------------
    def _pressure_coordinates(self):
        """``(T, sizes)``: pressures ``p = T q`` in symmetry-class coordinates ``q``.

        Without a mirror symmetry ``T`` is the identity (nodal pressures, one class).
        """
        if "_pq" not in self.__dict__:
            cc = class_coordinates(self._key)
            n = self.n_fluid
            self._pq = cc if cc is not None else (sp.identity(n, format="csr"), (n,))
        return self._pq

    def _fluid_q(self):
        """H, L, D and the coupling in class coordinates (``T^T H T``, ..., ``T^T S``).

        Only the first class is loaded: the coupling rows of the others vanish by
        symmetry (checked) and are set to exact zeros, so those pressures stay exactly
        zero and their blocks are never factorized.
        """
        if "_fq" in self.__dict__:
            return self._fq
        fl = self.fluid
        t, sizes = self._pressure_coordinates()
        tt = t.T.tocsr()
        edges = np.cumsum((0,) + sizes)
        mats = []
        for a in (fl.H, fl.L, fl.D):
            full = (tt @ a @ t).tocsr()
            # block diagonal by symmetry; the couplings between classes are round-off
            blocks = [full[i:j, i:j] for i, j in zip(edges[:-1], edges[1:])]
            diag = sp.block_diag(blocks, format="csr")
            off = full - diag
            if off.nnz and abs(off).max() > 1e-12 * max(abs(full).max(), 1e-300):
                raise RuntimeError("the fluid matrices are not block diagonal by class")
            mats.append(diag)
        h, lm, d = mats
        s = (tt @ self._S).tocsr()
        if len(sizes) > 1:
            rest = abs(s[sizes[0]:]).max() if s[sizes[0]:].nnz else 0.0
            if rest > 1e-12 * abs(s).max():
                raise RuntimeError("the band load is not in the first symmetry class")
            s = sp.vstack([s[:sizes[0]], sp.csr_matrix((self.n_fluid - sizes[0],
                                                        s.shape[1]))]).tocsr()
        for a in (h, lm, d):
            a.eliminate_zeros()
        self._fq = (h, lm, d, s)
        return self._fq

    def _full_block(self, ms, cs, ks):
        """Eq. 10 blocks ``[[M, 0], [rho S, L]]``, ``[[C, 0], [0, D]]``, ``[[K, -g S^T], [0, H]]``.

        ``g`` is the symmetry factor (2 for a half model: the structure carries the load
        of both halves, the fluid equation is that of the meshed half). The pressures
        are in symmetry-class coordinates (:meth:`nodal_pressure` maps them back).
        """
        h, lm, d, S = self._fluid_q()
        m = sp.bmat([[sp.csr_matrix(ms), None], [self._rho * S, lm]], format="csr")
        c = sp.bmat([[sp.csr_matrix(cs), None], [None, d]], format="csr")
        k = sp.bmat([[sp.csr_matrix(ks), -self._sym * S.T], [None, h]], format="csr")
        return m, c, k

    def nodal_pressure(self, q: np.ndarray) -> np.ndarray:
        """Nodal pressures from ``full`` DOF vectors ``q`` (last axis ``n_dof``).

        The ``full`` formulation's pressure unknowns are symmetry-class coordinates
        :math:`q_p` with :math:`p = Tq_p`
        (:func:`~contband.systems.fluid.domain.coupling_class_basis`).
        """
        if self._form != "full":
            raise ValueError("nodal_pressure needs formulation='full'")
        t, _ = self._pressure_coordinates()
        q = np.asarray(q)
        return np.asarray(t @ q[..., self._n_s:].T).T

    def _matrices(self):
        if "_mck" not in self.__dict__:
            s = self.string
            self._mck = (self._full_block(s.mass(), s.damping(), s.stiffness())
                         if self._form == "full" else (s.mass(), s.damping(), s.stiffness()))
        return self._mck

    def mass(self):
        """Structural mass, or the Eq. 10 block mass ``[[M, 0], [rho S, L]]`` (full)."""
        return self._matrices()[0]

    def damping(self):
        """Structural damping + gyroscopic, or ``[[C, 0], [0, D]]`` (full)."""
        return self._matrices()[1]

    def stiffness(self):
        """Structural stiffness, or ``[[K, -S^T], [0, H]]`` (full)."""
        return self._matrices()[2]

    def epmc_matrix(self):
        """The structural mass only: the EPMC damping acts on the band, not on the air."""
        if self._form != "full":
            return self.string.mass()
        ms = sp.csr_matrix(self.string.mass())
        return sp.block_diag([ms, sp.csr_matrix((self.n_fluid, self.n_fluid))], format="csr")

    def linear_dofs(self):
        """The pressures of the ``full`` formulation, one group per symmetry class."""
        if self._form != "full":
            return None
        _, sizes = self._pressure_coordinates()
        edges = self._n_s + np.cumsum((0,) + sizes)
        return [np.arange(a, b) for a, b in zip(edges[:-1], edges[1:])]

    # -- nonlinear part (string DOFs only) ---------------------------------------------------
    @property
    def tangent_pattern(self):
        """The string's pattern (the fluid is linear)."""
        return self.string.tangent_pattern

    def nonlinear_force(self, q, qd):
        """The string's geometric nonlinearity; zero on pressure DOFs."""
        ns = self._n_s
        f = self.string.nonlinear_force(q[:, :ns], qd[:, :ns])
        if self._form != "full":
            return f
        out = np.zeros_like(q)
        out[:, :ns] = f
        return out

    def nonlinear_tangent(self, q, qd):
        """The string's tangent on its pattern."""
        ns = self._n_s
        return self.string.nonlinear_tangent(q[:, :ns], qd[:, :ns])

    def excitation(self):
        """The string's point force (padded with zeros on the pressures)."""
        out = []
        for e in self.string.excitation():
            if self._form == "full":
                z = np.zeros(self.n_fluid)
                out.append(Excitation(e.harmonic, np.concatenate([e.cos, z]),
                                      np.concatenate([e.sin, z])))
            else:
                out.append(e)
        return tuple(out)

    # -- condensed fluid -----------------------------------------------------------------------
    def _setup_modal(self) -> None:
        n_modes = int(self.p["n_modes"])
        theta, phi = fluid_modes(self._key, n_modes)
        self.modal_theta = theta
        S = self._S
        self._sigma = np.asarray(phi.T @ S)  # (n_modes, n_s)
        delta = phi.T @ (self.fluid.D @ phi)
        if self.p["modal_damping"] == "diagonal":
            delta = np.diag(np.diag(delta))
        self._delta = delta
        self._delta_diagonal = not np.any(delta - np.diag(np.diag(delta)))
        self._static = None
        truncated = 0 < n_modes < self.n_fluid - 1
        ix = np.ix_(self._wcols, self._wcols)
        if truncated and self.p["static_correction"] == "yes":
            # residual flexibility S^T (H^+ - Phi Theta^-1 Phi^T) S; S^T H^+ S is the
            # added mass per unit density (of the half model: / symmetry)
            self._static = -(self._sigma.T @ (self._sigma / theta[:, None]))
            self._static[ix] += unit_added_mass(self._key) / self._sym
        self._sigma_w = np.ascontiguousarray(self._sigma[:, self._wcols])
        self._static_w = None if self._static is None else self._static[ix]

    def _condensed(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """:math:`G(s) = S^T\\hat Z(s)^{-1}S` and :math:`dG/ds` (cached per ``s``).

        The cache and the reduced bases behind it are shared by the systems on the same
        fluid within one run (:mod:`contband._core.scope`), so the value at ``s`` does
        not depend on what ran before in the process.
        """
        cache = scope.cached(self._cache_key, OrderedDict)
        if s in cache:
            cache.move_to_end(s)
            return cache[s]
        # only the transverse DOFs couple to the air: work on their columns
        if self._form == "modal" and self._delta_diagonal:
            # diagonal modal damping (or none): divisions only, [KL09] Eq. 24
            sw = self._sigma_w
            d = self.modal_theta - s * s + 1j * s * np.diag(self._delta)
            y = sw / d[:, None]
            gw = sw.T @ y
            dgw = -y.T @ (((-2.0 * s) + 1j * np.diag(self._delta))[:, None] * y)
        elif self._form == "modal":
            # full projected damping: a dense modal system per s, solved through a
            # certified reduced basis like the decomposed fluid
            gw, dgw = modal_basis(self._key, int(self.p["n_modes"])).condensed(s)
        else:
            if self.p["fluid_solver"] == "reduced":
                gw, dgw = condensation_basis(self._key).condensed(s)
            else:
                fl = self.fluid
                z = fl.H - (s * s) * fl.L + (1j * s) * fl.D
                # Z is complex symmetric: a symmetric ordering with diagonal pivots, with
                # a backward-error check and a pivoted fallback
                sw = self._S_w  # only the transverse DOFs couple to the air
                y = solve_symmetric(z, sw, f"the fluid operator H - s^2 L + isD at s = {s:.6g}")
                gw = sw.T @ y
                dgw = -(y.T @ ((-2.0 * s) * (fl.L @ y) + 1j * (fl.D @ y)))
        if self._form == "modal" and self._static is not None:
            gw = gw + self._static_w
        n = self._n_s
        g = np.zeros((n, n), complex)
        dg = np.zeros((n, n), complex)
        ix = np.ix_(self._wcols, self._wcols)
        g[ix], dg[ix] = gw, dgw
        g, dg = self._sym * np.asarray(g), self._sym * np.asarray(dg)
        cache[s] = (g, dg)
        if len(cache) > 64:
            cache.popitem(last=False)
        return g, dg

    def harmonic_operator(self, k: int, omega: float):
        """Condensed fluid :math:`Z_k(\\omega)` (decomposed/modal) or the pressure gauge (full)."""
        if self._form == "full":
            if k != 0:
                return None
            # fix the free mean pressure of the static harmonic (exact, S^T 1 = 0): at the
            # first coordinate of the class of even fields, which the constant belongs to.
            # Built once per fluid matrix (every residual asks for it), read-only
            hit = self.__dict__.get("_gauge")
            if hit is not None and hit[0] is self.fluid.H and hit[1] == self.n_dof:
                return hit[2]
            _, sizes = self._pressure_coordinates()
            i = self._n_s + (sizes[0] + sizes[1] if len(sizes) == 4 else
                             sizes[0] if len(sizes) == 2 else 0)
            scale = float(abs(self.fluid.H.diagonal()).mean())
            z = sp.csr_matrix(([scale], ([i], [i])), shape=(self.n_dof, self.n_dof))
            dz = sp.csr_matrix((self.n_dof, self.n_dof))
            for a in (z, dz):
                for v in (a.data, a.indices, a.indptr):
                    v.flags.writeable = False
            self._gauge = (self.fluid.H, self.n_dof, (z, dz))
            return z, dz
        if k == 0 or self._rho == 0.0:
            return None
        s = k * omega
        g, dg = self._condensed(s)
        z = -self._rho * s * s * g
        dz = -self._rho * k * (2.0 * s * g + s * s * dg)
        return z, dz

    def harmonic_operator_derivative(self, name: str, k: int, omega: float):
        """:math:`\\partial Z_k/\\partial\\rho_f = Z_k/\\rho_f`; other parameters do not enter."""
        if name != "air_density" or self._form == "full" or k == 0:
            return None
        s = k * omega
        return -s * s * self._condensed(s)[0]

    # -- parameters ------------------------------------------------------------------------
    def linear_derivative(self, name: str) -> LinearDerivative:
        """String parameters act on the structural blocks; ``air_density`` on Eq. 10's ``rho S``."""
        self.require_continuable(name)
        if name == "air_density":
            if self._form == "full":
                ns, nf = self._n_s, self.n_fluid
                dm = sp.bmat([[sp.csr_matrix((ns, ns)), sp.csr_matrix((ns, nf))],
                              [self._fluid_q()[3], sp.csr_matrix((nf, nf))]], format="csr")
                return LinearDerivative(dM=dm)
            return LinearDerivative()
        d = self.string.linear_derivative(name)
        if self._form != "full":  # the EPMC matrix is the string's mass
            return LinearDerivative(d.dM, d.dC, d.dK, d.dexcitation, dMxi=d.dM)
        nf = self.n_fluid

        def pad(a):
            if a is None:
                return None
            return sp.block_diag([sp.csr_matrix(a), sp.csr_matrix((nf, nf))], format="csr")

        exc = tuple(Excitation(e.harmonic, np.concatenate([e.cos, np.zeros(nf)]),
                               np.concatenate([e.sin, np.zeros(nf)])) for e in d.dexcitation)
        return LinearDerivative(pad(d.dM), pad(d.dC), pad(d.dK), exc, dMxi=pad(d.dM))

    def nonlinear_force_derivative(self, name, q, qd):
        """Through the string (Young's modulus)."""
        d = self.string.nonlinear_force_derivative(name, q[:, :self._n_s], qd[:, :self._n_s])
        if d is None or self._form != "full":
            return d
        out = np.zeros_like(q)
        out[:, :self._n_s] = d
        return out

    # -- reporting ---------------------------------------------------------------------------
    def amplitude_dof(self) -> int:
        """Mid-span transverse DOF of the string."""
        return self.string.amplitude_dof()

    def span_dofs(self):
        """Transverse string DOFs."""
        return self.string.w_dofs

    def dof_scale(self) -> np.ndarray:
        """1 for the string DOFs; :math:`\\rho_f\\omega_{l0}^2 L` (Pa per m) for pressures."""
        out = np.ones(self.n_dof)
        out[self._n_s:] = max(self._rho, 1e-3) * self.omega_l0**2 * self.p["length"]
        return out

    def amplitude_scale(self) -> float:
        """Span L."""
        return self.string.amplitude_scale()

    def frequency_scale(self) -> float:
        """:math:`\\omega_{l0}` of the string in vacuum (the paper's normalisation)."""
        return self.string.frequency_scale()

    @property
    def omega_l0(self) -> float:
        """:math:`\\omega_{l0} = \\pi c/L`."""
        return self.string.omega_l0

    @threads.managed
    def condensed_operator(self, omega: complex):
        """:math:`Z(\\omega) = -\\rho_f\\omega^2 S^T\\hat Z(\\omega)^{-1}S`, complex frequency.

        Used by the linear analysis; independent of ``formulation``.
        """
        fl = self.fluid
        z = (fl.H - omega**2 * fl.L + 1j * omega * fl.D).astype(complex).tocsc()
        y = spla.splu(z).solve(self._S.toarray().astype(complex))
        return -self._rho * omega**2 * self._sym * np.asarray(self._S.T @ y)

    @threads.managed
    def static_added_mass(self) -> np.ndarray:
        """Incompressible added mass :math:`\\rho_f S^TH^+S` in the string's DOF layout.

        The low-frequency limit of :math:`-Z_1(\\omega)/\\omega^2`: rigid walls (the
        radiation faces do not enter the incompressible limit), a half model doubled
        (symmetry factor). The ``modal`` formulation returns the limit of its own
        (possibly truncated) fluid model, :math:`-\\mathrm{Re}\\,Z_1(\\omega)/\\omega^2` at
        :math:`\\omega = 10^{-4}\\omega_{l0}`, so that it matches that model.
        """
        s = self.string
        out = np.zeros((s.n_dof, s.n_dof))
        if self._rho == 0.0:
            return out
        if self._form == "modal":
            w = 1e-4 * self.omega_l0
            ma = -np.real(self.harmonic_operator(1, w)[0]) / w**2
            return 0.5 * (ma + ma.T)
        idx = np.asarray(s.w_dofs)[self.fluid.string_nodes - 1]
        out[np.ix_(idx, idx)] = self._rho * unit_added_mass(self._key)
        return out

    @threads.managed
    def added_mass_ratio(self, mode: int = 1) -> float:
        """Added-to-band mass ratio :math:`\\mu` of transverse mode ``mode`` at V = 0.

        :math:`\\mu = \\varphi^TM_a\\varphi/\\varphi^TM\\varphi`.

        :math:`M_a` is :meth:`static_added_mass`, :math:`\\varphi` the mode of the band
        with that added mass at rest (real). The stationary-added-mass formula
        :math:`F_n = n(1-V^2)/\\sqrt{1+\\mu(1-V^2)}` (physics notes §3) uses it.
        """
        s = self.string.with_params(velocity=0.0)
        w = np.asarray(s.w_dofs)
        ma = self.static_added_mass()[np.ix_(w, w)]
        m = s.mass()[np.ix_(w, w)]
        _, vec = sla.eigh(s.stiffness()[np.ix_(w, w)], m + ma)
        phi = vec[:, mode - 1]
        return float(phi @ ma @ phi / (phi @ m @ phi))

    @threads.managed
    def coupled_linear_mode(self, mode: int = 1):
        """``(omega, xi, phi)`` of the physical coupled linear mode ``mode`` (string DOFs).

        The mode is identified on the string with the incompressible added mass
        (:func:`~contband.systems.linear.string_mode`: refuses V = 1, follows supercritical
        modes in V from V = 1+ and says where a mode loses its real frequency), then
        refined on the exact condensed fluid (:func:`~contband.systems.linear.coupled_mode`
        started from it: compressibility and radiation damping).
        """
        from contband._core.errors import NoSolutionError
        from contband.systems.linear import coupled_mode, string_mode

        ma = self.static_added_mass()
        try:
            omega0, phi0 = string_mode(self.string, mode, added_mass=ma,
                                       label="'band' (incompressible added mass)")
        except NoSolutionError as exc:
            if self.p["velocity"] <= 1.0 or self._rho == 0.0:
                raise
            mu = self.added_mass_ratio(mode)
            vd = float(np.sqrt(1.0 + 1.0 / mu))
            raise NoSolutionError(
                f"{exc} (for comparison, a uniform stationary added mass, mu = {mu:.3g} as on "
                f"mode {mode} at V = 0, would lose the real frequency at V = sqrt(1 + 1/mu) = "
                f"{vd:.4f}; the FE air's added mass falls as the mode's wavenumber grows "
                "along the supercritical branch)") from None
        cond = self if self._form != "full" else self.with_params(formulation="decomposed")
        return coupled_mode(cond, mode, start=(omega0, phi0))

    def linear_mode(self, mode: int):
        """Linear coupled mode ``mode`` for backbone starts (real-frequency EPMC problem).

        Solves :math:`(K - \\omega^2M + i\\omega(C - \\xi M) + Z_1(\\omega))\\varphi = 0` for real
        :math:`\\omega, \\xi` from the physically identified mode
        (:meth:`coupled_linear_mode`); for the ``full`` formulation the pressures follow
        from the fluid equation.
        """
        omega, xi, phi = self.coupled_linear_mode(mode)
        if self._form != "full":
            return omega, phi
        fl = self.fluid
        z = (fl.H - omega**2 * fl.L + 1j * omega * fl.D).astype(complex).tocsc()
        p = spla.splu(z).solve(self._rho * omega**2 * (self._S @ phi))
        t, _ = self._pressure_coordinates()
        return omega, np.concatenate([phi, t.T @ p])

    def metadata(self) -> dict[str, Any]:
        """String metadata, fluid mesh summary and the fluid settings."""
        md = super().metadata()
        md["string"] = self.string.metadata()
        md["fluid"] = {"n_fluid": self.n_fluid, "mesh": self.mesh.summary(),
                       "radiating_faces": list(self.fluid.radiating_faces),
                       "symmetry_factor": self._sym}
        return md
