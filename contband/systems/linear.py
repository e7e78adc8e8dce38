"""Linear analysis of the (gyroscopic) string models: natural frequencies and complex modes."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from contband._core.errors import ParameterError
from contband.systems._base import System


class ComplexFrequencyWarning(RuntimeWarning):
    """Some eigenvalues of the linear problem are not purely imaginary (growth or decay)."""


class LinearModes(NamedTuple):
    r"""Result of :func:`linear_modes`.

    Attributes
    ----------
    omega : numpy.ndarray
        Positive frequencies :math:`\omega_n = \operatorname{Im}\lambda_n > 0` (rad/s),
        ascending, shape ``(n_modes,)``.
    shapes : numpy.ndarray
        Complex mode shapes :math:`\varphi_n` as columns, shape ``(n_dof, n_modes)``,
        scaled so that the largest component has modulus 1 and is real positive.
    eigenvalues : numpy.ndarray
        The complex eigenvalues :math:`\lambda_n = -\sigma_n + i\omega_n` of the
        selected modes, shape ``(n_modes,)``.
    unstable : numpy.ndarray
        Eigenvalues (with :math:`\operatorname{Im}\lambda \ge 0`) excluded from
        ``omega`` because they are unstable or, for an undamped system, not purely
        imaginary (flutter pairs :math:`\pm\sigma + i\omega` and divergence
        :math:`\lambda` real), ascending in :math:`\operatorname{Im}\lambda`.
    omega_undamped : numpy.ndarray
        Undamped natural frequencies (rad/s), ascending, as many as ``omega``: the
        eigenproblem with the dissipative (symmetric) part of :math:`C` removed and the
        gyroscopic (skew) part kept; equal to ``omega`` for an undamped system. For light
        damping entry ``n`` is the same mode as ``omega[n]`` (``omega`` is the damped
        :math:`\omega_d = \omega_n\sqrt{1 - \zeta_n^2}` for viscous modal damping).
    damping_ratio : numpy.ndarray
        :math:`\zeta_n = -\operatorname{Re}\lambda_n/|\lambda_n|` of the selected modes.
    """

    omega: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray
    unstable: np.ndarray
    omega_undamped: np.ndarray = np.empty(0)
    damping_ratio: np.ndarray = np.empty(0)

    @property
    def growth_rate(self) -> np.ndarray:
        r""":math:`\operatorname{Re}\lambda_n` (1/s); positive means an unstable mode."""
        return self.eigenvalues.real


def linear_modes(system: System, n_modes: int = 6, rtol: float = 1e-8) -> LinearModes:
    r"""Natural frequencies and complex modes of :math:`M\ddot q + C\dot q + Kq = 0`.

    With :math:`q = \varphi e^{\lambda t}`, :math:`\lambda = i\omega`, the quadratic
    eigenproblem

    .. math::

        (-\omega^2 M + i\omega C + K)\varphi = (\lambda^2 M + \lambda C + K)\varphi = 0

    is solved in the first-order companion form

    .. math::

        \begin{bmatrix} 0 & I \\ -K & -C \end{bmatrix}
        \begin{bmatrix} \varphi \\ \lambda\varphi \end{bmatrix}
        = \lambda
        \begin{bmatrix} I & 0 \\ 0 & M \end{bmatrix}
        \begin{bmatrix} \varphi \\ \lambda\varphi \end{bmatrix}

    with :func:`scipy.linalg.eig` (dense; the structural models are small). For the
    undamped moving string :math:`C = G` is skew and :math:`K` symmetric, so the
    eigenvalues come in pairs :math:`\pm i\omega`; supercritically (:math:`V > 1`)
    :math:`K` is indefinite, but the gyroscopic coupling keeps the eigenvalues imaginary
    (gyroscopic stabilisation) for the continuum. The Galerkin FE discretisation,
    however, has *spurious short-wave flutter* for :math:`V > 1`: its dispersion relation
    loses the gyroscopic term at :math:`kh \to \pi` (:math:`\sin kh \to 0`) while
    :math:`K` stays negative, so grid-scale modes become complex pairs
    :math:`\pm\sigma + i\omega` (and a real divergence pair). Such eigenvalues are
    separated into :attr:`LinearModes.unstable` and a :class:`ComplexFrequencyWarning`
    is issued; ``omega`` holds the neutrally stable (undamped) or non-growing (damped)
    modes with :math:`\operatorname{Im}\lambda > 0`.

    Parameters
    ----------
    system
        Any :class:`~contband.systems._base.System` (only ``M, C, K`` are used).
    n_modes
        Number of lowest positive frequencies to return (fewer if fewer exist).
    rtol
        Relative tolerance (w.r.t. :math:`\max|\lambda|`) below which a real or
        imaginary part is considered zero.

    Returns
    -------
    LinearModes
        Frequencies (rad/s, ascending), complex shapes and eigenvalues.
    """
    m, c, k = system.mass(), system.damping(), system.stiffness()
    n = m.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[zero, eye], [-k, -c]])
    b = np.block([[eye, zero], [zero, m]])
    lam, vec = sla.eig(a, b)
    finite = np.isfinite(lam)
    lam, vec = lam[finite], vec[:, finite]
    scale = np.max(np.abs(lam)) if lam.size else 1.0
    tol = rtol * scale

    undamped = np.allclose(c, -c.T, atol=1e-14 * max(1.0, np.abs(c).max()))
    if undamped:
        bad = np.abs(lam.real) > tol
    else:
        bad = lam.real > tol
    real = np.abs(lam.imag) <= tol
    if np.any(bad):
        warnings.warn(
            f"{int(np.sum(bad & real))} real (divergence) and {int(np.sum(bad & ~real))} "
            f"complex (flutter) {'non-imaginary' if undamped else 'growing'} eigenvalues; "
            "they are returned in LinearModes.unstable",
            ComplexFrequencyWarning,
            stacklevel=2,
        )
    sel = bad & (lam.imag >= -tol)
    unstable = lam[sel][np.argsort(lam[sel].imag)]

    pos = (lam.imag > tol) & ~bad
    lam, vec = lam[pos], vec[:n, pos]
    order = np.argsort(lam.imag)[:n_modes]
    lam, vec = lam[order], vec[:, order]
    # Normalise: largest component real positive with modulus 1.
    imax = np.argmax(np.abs(vec), axis=0)
    piv = vec[imax, np.arange(vec.shape[1])]
    vec = vec / piv
    return LinearModes(omega=lam.imag.copy(), shapes=vec, eigenvalues=lam, unstable=unstable,
                       omega_undamped=_undamped(m, c, k, lam.size, rtol),
                       damping_ratio=-lam.real / np.abs(lam))


def _undamped(m, c, k, n_modes: int, rtol: float) -> np.ndarray:
    """Lowest ``n_modes`` frequencies without the dissipative part of ``c`` (ascending)."""
    sym, skew = 0.5 * (c + c.T), 0.5 * (c - c.T)
    scale = max(float(np.abs(c).max(initial=0.0)), 1e-300)
    if np.abs(skew).max(initial=0.0) <= 1e-14 * scale:
        try:
            lam2 = sla.eigh(k, m, eigvals_only=True)
        except (np.linalg.LinAlgError, ValueError):
            lam2 = None
        if lam2 is not None:
            lam2 = lam2[lam2 > rtol * max(np.abs(lam2).max(initial=0.0), 1e-300)]
            return np.sqrt(np.sort(lam2))[:n_modes]
    elif np.abs(sym).max(initial=0.0) == 0.0:
        pass  # purely gyroscopic: the modes above are already undamped
    n = m.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    lam = sla.eig(np.block([[zero, eye], [-k, -skew]]), np.block([[eye, zero], [zero, m]]),
                  right=False)
    lam = lam[np.isfinite(lam)]
    tol = rtol * (np.abs(lam).max(initial=0.0) or 1.0)
    pos = lam[(lam.imag > tol) & (np.abs(lam.real) <= tol)]
    return np.sort(pos.imag)[:n_modes]


def frequency_ratios(system: System, n_modes: int = 6) -> np.ndarray:
    r"""Non-dimensional frequencies :math:`F_n = \omega_n/\omega_{l0}` of a string model.

    Parameters
    ----------
    system
        A system with an ``omega_l0`` attribute (e.g.
        :class:`~contband.systems.string.vacuum.VacuumString`).
    n_modes
        Number of modes.

    Returns
    -------
    numpy.ndarray
        :math:`F_n`, ascending; compare with
        :func:`contband.references.moving_string_frequencies` (:math:`n|1-V^2|`).
    """
    return linear_modes(system, n_modes).omega / system.omega_l0  # type: ignore[attr-defined]


def coupled_mode(system: System, mode: int = 1, ref_dof: int | None = None,
                 tol: float = 1e-12, max_iter: int = 30) -> tuple[float, float, np.ndarray]:
    r"""Linear mode of a system with a frequency-dependent harmonic operator (EPMC form).

    For a condensed subsystem (e.g. the fluid of [KL09] §3.1) the linear problem is a
    *nonlinear* eigenproblem. It is solved for a real frequency :math:`\omega` and the
    EPMC damping :math:`\xi` that makes the free motion periodic,

    .. math::

        \left(K - \omega^2 M + i\omega(C - \xi M_\xi) + Z_1(\omega)\right)\varphi = 0,
        \qquad \varphi_r = 1,

    which is exactly the small-amplitude limit of the HB backbone
    (:class:`~contband.analyses.problems.Backbone`); :math:`\xi/(2\omega)` is the modal
    damping ratio (radiation). Without dissipation :math:`\xi = 0` and :math:`\omega` is
    the undamped coupled eigenfrequency. The start comes from a few fixed-point passes
    with the added mass :math:`-\mathrm{Re}\,Z_1(\omega)/\omega^2`, then Newton with the
    exact :math:`\partial Z_1/\partial\omega`.

    Returns
    -------
    omega, xi : float
    phi : numpy.ndarray
        Complex shape with :math:`\varphi_r = 1` (``r``: ``ref_dof``, else the system's
        amplitude DOF, or the largest component if that DOF is near a node of the mode).
    """
    m, c, k = (np.asarray(a.toarray() if hasattr(a, "toarray") else a, dtype=float)
               for a in (system.mass(), system.damping(), system.stiffness()))
    me = system.epmc_matrix()
    me = np.asarray(me.toarray() if hasattr(me, "toarray") else me, dtype=float)
    n = m.shape[0]
    r = system.amplitude_dof() if ref_dof is None else ref_dof

    def zop(w):
        op = system.harmonic_operator(1, w)
        if op is None:
            return np.zeros((n, n), complex), np.zeros((n, n), complex)
        z, dz = op
        return np.asarray(z, dtype=complex), np.asarray(dz, dtype=complex)

    # start: QEP with the added mass at the current frequency estimate
    omega = None
    for _ in range(6):
        ma = np.zeros((n, n)) if omega is None else -np.real(zop(omega)[0]) / omega**2
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
        b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m + ma]])
        lam, vec = sla.eig(a, b)
        keep = np.isfinite(lam) & (lam.imag > 0)
        lam, vec = lam[keep], vec[:n, keep]
        order = np.argsort(lam.imag)
        if order.size < mode:
            raise ParameterError(f"mode must be between 1 and {order.size}, got {mode}")
        j = order[mode - 1]
        omega_new = float(lam[j].imag)
        if ref_dof is None and abs(vec[r, j]) < 0.1 * np.max(np.abs(vec[:, j])):
            r = int(np.argmax(np.abs(vec[:, j])))  # the default DOF is near a node
        phi = vec[:, j] / vec[r, j]
        if omega is not None and abs(omega_new - omega) < 1e-6 * omega_new:
            omega = omega_new
            break
        omega = omega_new
    xi = 0.0
    free = np.flatnonzero(np.arange(n) != r)
    for _ in range(max_iter):
        z, dz = zop(omega)
        a = k - omega**2 * m + 1j * omega * (c - xi * me) + z
        res = a @ phi
        if np.linalg.norm(res) <= tol * np.linalg.norm(k) * np.linalg.norm(phi):
            break
        da_dw = -2.0 * omega * m + 1j * (c - xi * me) + dz
        cols = np.column_stack([a[:, free], da_dw @ phi, -1j * omega * (me @ phi)])
        # real unknowns: Re/Im of phi_free, omega, xi
        jr = np.block([[cols[:, :-2].real, -cols[:, :-2].imag, cols[:, -2:].real],
                       [cols[:, :-2].imag, cols[:, :-2].real, cols[:, -2:].imag]])
        step = np.linalg.solve(jr, -np.concatenate([res.real, res.imag]))
        nf = free.size
        phi = phi.copy()
        phi[free] += step[:nf] + 1j * step[nf:2 * nf]
        omega += step[-2]
        xi += step[-1]
    else:
        raise ParameterError(f"the coupled linear mode {mode} did not converge")
    return float(omega), float(xi), phi
