r"""Linear frequencies of the band in air ([KL09] Fig. 2): helpers for studies and the CLI.

Three small tools on top of :func:`contband.systems.linear.coupled_mode`:

* :func:`linear_frequency` / :func:`frequency_vs_velocity`: the non-dimensional frequency
  :math:`F = \omega/\omega_{l0}` and the EPMC damping ratio :math:`\xi/(2\omega)` of a
  model (vacuum: :func:`~contband.systems.linear.linear_modes`; in air: the coupled
  real-frequency problem), optionally over a range of transport speeds.
* :func:`static_added_mass_matrix` / :func:`modal_mass_ratio`: the incompressible FE added
  mass :math:`\rho_f S^TH^+S` in the string's DOF layout and its Rayleigh quotient
  :math:`\mu = \varphi^HM_a\varphi/\varphi^HM\varphi` on a mode shape, for the
  stationary-added-mass formula :math:`F = (1-V^2)/\sqrt{1+\mu(1-V^2)}` (physics notes §3).
* :func:`complex_eigenvalue`: the true complex eigenvalue :math:`\lambda` of the damped
  coupled problem :math:`(\lambda^2M + \lambda C + K + Z(\lambda/i))\varphi = 0`
  (Newton on :math:`(\varphi, \lambda)` with :math:`\varphi_r = 1`; no determinant).

Note: the EPMC :math:`\xi` damps the *structural* mass only, so in air
:math:`\xi/(2\omega) \approx (1+\mu)\,\zeta` overstates the true modal damping ratio
:math:`\zeta = -\mathrm{Re}\lambda/|\lambda|` by the total-to-structural mass ratio
(about 12 for the paper's band).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

from contband._core.errors import ContbandError, ParameterError
from contband._core.linalg import solve_symmetric
from contband.systems._base import System
from contband.systems.linear import (
    ComplexFrequencyWarning,
    linear_modes,
    string_mode,
)


def _dense(a) -> np.ndarray:
    return np.asarray(a.toarray() if hasattr(a, "toarray") else a)


def _in_air(system: System) -> bool:
    return hasattr(system, "condensed_operator")


def linear_frequency(system: System, mode: int = 1) -> tuple[float, float, np.ndarray]:
    """``(F, zeta, phi)`` of linear mode ``mode``: ``F = omega/omega_l0``, damping ratio.

    The mode is identified physically at any speed: in air by
    ``BandInAir.coupled_linear_mode`` (then ``zeta = xi/(2 omega)``, the EPMC ratio), for a
    vacuum string by :func:`~contband.systems.linear.string_mode` (``zeta = -Re lambda /
    |lambda|``). Both raise :class:`~contband._core.errors.NoSolutionError` at the
    critical speed, for modes that lose their real frequency above it, and for grid-scale
    FE modes. Other systems: the quadratic eigenproblem (:func:`linear_modes`).
    """
    scale = system.frequency_scale()
    if _in_air(system):
        omega, xi, phi = system.coupled_linear_mode(mode)  # type: ignore[attr-defined]
        return omega / scale, xi / (2.0 * omega), phi
    if hasattr(system, "grid_scale_fraction"):
        omega, phi, lam = string_mode(system, mode, return_eigenvalue=True)
        return float(omega / scale), float(-lam.real / abs(lam)), phi
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ComplexFrequencyWarning)
        lm = linear_modes(system, mode)
    if lm.omega.size < mode:
        raise ParameterError(f"mode must be between 1 and {lm.omega.size}, got {mode}")
    lam = lm.eigenvalues[mode - 1]
    return float(lm.omega[mode - 1] / scale), float(-lam.real / abs(lam)), lm.shapes[:, mode - 1]


def frequency_vs_velocity(system_factory: Callable[[float], System], velocities: Sequence[float],
                          mode: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``F(V)`` and ``zeta(V)`` of mode ``mode`` for ``system_factory(V)``.

    Speeds at which the linear problem fails (e.g. divergence of a coupled mode above
    V = 1) give NaN.
    """
    f = np.full(len(velocities), np.nan)
    z = np.full(len(velocities), np.nan)
    for i, v in enumerate(velocities):
        try:
            f[i], z[i], _ = linear_frequency(system_factory(float(v)), mode)
        except (ContbandError, np.linalg.LinAlgError):
            pass
    return f, z


def static_added_mass_matrix(band) -> np.ndarray:
    """Incompressible added mass :math:`\\rho_f S^TH^+S` of a :class:`BandInAir`, string DOFs.

    ``band.static_added_mass()``: rigid walls (the radiation faces do not enter the
    incompressible limit), in the string's ``(n_dof, n_dof)`` layout; a half model is
    doubled (symmetry factor).
    """
    return band.static_added_mass()


def modal_mass_ratio(band, phi: np.ndarray) -> float:
    """:math:`\\mu = \\varphi^HM_a\\varphi/\\varphi^HM\\varphi` on the string DOFs of ``phi``."""
    phi = np.asarray(phi)[: band.string.n_dof]
    ma = static_added_mass_matrix(band)
    m = _dense(band.string.mass())
    return float(np.real(np.vdot(phi, ma @ phi)) / np.real(np.vdot(phi, m @ phi)))


def complex_eigenvalue(band, mode: int = 1, tol: float = 1e-11, max_iter: int = 40,
                       start: tuple[float, float, np.ndarray] | None = None
                       ) -> tuple[complex, np.ndarray]:
    """True complex eigenvalue :math:`\\lambda` of the damped coupled linear problem.

    Solves :math:`T(\\lambda)\\varphi = (\\lambda^2M + \\lambda C + K + Z(\\lambda/i))\\varphi
    = 0`, :math:`\\varphi_r = 1` (mid-span), by Newton in the complex unknowns
    :math:`(\\varphi_{free}, \\lambda)`, with :math:`Z` from ``band.condensed_operator``
    (analytic in :math:`\\lambda`; :math:`Z'` by a complex central difference, so Newton
    is quasi-exact while the residual is exact). Started from the EPMC mode
    (:func:`coupled_mode`): :math:`\\lambda_0 = -\\xi/2 + i\\omega`.

    Returns
    -------
    lam : complex
        :math:`\\lambda = -\\sigma + i\\omega_d`; damping ratio
        :math:`-\\mathrm{Re}\\lambda/|\\lambda|`.
    phi : numpy.ndarray
        Complex string shape with :math:`\\varphi_r = 1`.
    """
    if band.formulation == "full":
        band = band.with_params(formulation="decomposed")
    m, c, k = (_dense(a).astype(float) for a in (band.mass(), band.damping(), band.stiffness()))
    n = m.shape[0]
    r = band.amplitude_dof()
    omega, xi, phi = band.coupled_linear_mode(mode) if start is None else start
    lam = complex(-0.5 * xi, omega)
    phi = np.asarray(phi, dtype=complex).copy()
    free = np.flatnonzero(np.arange(n) != r)

    def z_of(lm):
        return band.condensed_operator(lm / 1j)

    knorm = np.linalg.norm(k)
    for _ in range(max_iter):
        t = lam * lam * m + lam * c + k + z_of(lam)
        res = t @ phi
        if np.linalg.norm(res) <= tol * knorm * np.linalg.norm(phi):
            return lam, phi
        h = 1e-5 * abs(lam)
        dz = (z_of(lam + h) - z_of(lam - h)) / (2.0 * h)
        dt = 2.0 * lam * m + c + dz
        jac = np.column_stack([t[:, free], dt @ phi])
        step = np.linalg.solve(jac, -res)
        phi[free] += step[:-1]
        lam += step[-1]
    raise ParameterError(f"the complex eigenvalue of coupled mode {mode} did not converge")


def undamped_frequency(band, mode: int = 1, omega0: float | None = None, n_iter: int = 4,
                       rtol: float = 1e-10) -> float:
    """Undamped coupled frequency by a real fixed point on the added mass (large meshes).

    Without radiation the condensed fluid is real: :math:`M_a(\\omega) = \\rho_f S^T(H -
    \\omega^2L)^{-1}S` (rigid walls). The quadratic eigenproblem with :math:`M + M_a(\\omega_j)`
    gives :math:`\\omega_{j+1}`; the map contracts strongly (compressibility is weak), so a
    good ``omega0`` needs one or two real sparse LUs (symmetric ordering), several times
    cheaper than :func:`coupled_mode` on the finest meshes. Returns ``omega`` (rad/s).
    """
    import scipy.linalg as sla

    if band.p["radiation"] != "none":
        raise ParameterError("undamped_frequency needs radiation=none")
    s = band.string
    m, c, k = (_dense(a).astype(float) for a in (s.mass(), s.damping(), s.stiffness()))
    n = m.shape[0]
    fl = band.fluid
    cols = fl.string_nodes - 1
    sm = fl.coupling(np.asarray(s.w_dofs)[cols], n)
    rhs = sm.toarray()
    rho, sym = float(band.p["air_density"]), band.mesh.symmetry_factor

    def qep(ma):
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
        b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m + ma]])
        lam = sla.eig(a, b, right=False)
        lam = lam[np.isfinite(lam) & (lam.imag > 0) & (np.abs(lam.real) < 1e-8 * np.abs(lam))]
        return float(np.sort(lam.imag)[mode - 1])

    omega = qep(static_added_mass_matrix(band)) if omega0 is None else float(omega0)
    for _ in range(n_iter):
        z = fl.H - omega**2 * fl.L
        y = solve_symmetric(z, rhs, f"the fluid operator H - omega^2 L at omega = {omega:.6g}")
        ma = rho * sym * np.asarray(sm.T @ y)
        new = qep(0.5 * (ma + ma.T))
        done = abs(new - omega) <= rtol * new
        omega = new
        if done:
            break
    return omega
