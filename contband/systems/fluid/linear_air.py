r"""Linear frequencies of the band in air ([KL09] Fig. 2): band physics for studies and the CLI.

Three small tools on top of :func:`contband.systems.linear.coupled_mode`:

* :func:`linear_frequency`: the non-dimensional frequency :math:`F = \omega/\omega_{l0}`
  and the EPMC damping ratio :math:`\xi/(2\omega)` of a model (vacuum:
  :func:`~contband.systems.linear.linear_modes`; in air: the coupled real-frequency
  problem).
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

import numpy as np

from contband._core import checks, threads
from contband._core.errors import ParameterError
from contband.systems._base import System
from contband.systems.linear import (
    MAX_ITER,
    ComplexFrequencyWarning,
    linear_modes,
    string_mode,
)


def _dense(a) -> np.ndarray:
    return np.asarray(a.toarray() if hasattr(a, "toarray") else a)


def _in_air(system: System) -> bool:
    return hasattr(system, "condensed_operator")


@threads.managed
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


@threads.managed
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
    checks.instance("band", band, System, "a BandInAir")
    mode = checks.integer("mode", mode, 1, band.n_dof)
    tol = checks.tolerance("tol", tol)
    max_iter = checks.integer("max_iter", max_iter, 1, MAX_ITER)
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

