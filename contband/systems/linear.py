"""Linear analysis of the (gyroscopic) string models: natural frequencies and complex modes."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from contband._core import checks, threads
from contband._core.errors import ContbandWarning, NoSolutionError, ParameterError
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
    grid_scale : numpy.ndarray or None
        Per mode, the share of its transverse energy at grid-scale wavenumbers
        (:meth:`VacuumString.grid_scale_fraction`); above :data:`GRID_SCALE_LIMIT` the
        mode is a discretisation artefact, not a mode of the continuum. ``None`` for
        systems without a spatial grid.
    """

    omega: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray
    unstable: np.ndarray
    omega_undamped: np.ndarray = np.empty(0)
    damping_ratio: np.ndarray = np.empty(0)
    grid_scale: np.ndarray | None = None

    @property
    def growth_rate(self) -> np.ndarray:
        r""":math:`\operatorname{Re}\lambda_n` (1/s); positive means an unstable mode."""
        return self.eigenvalues.real


@threads.managed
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
    checks.instance("system", system, System, "a contband System")
    n_modes = checks.integer("n_modes", n_modes, 1)
    rtol = checks.number("rtol", rtol, positive=True, hi=0.1)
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
    grid = getattr(system, "grid_scale_fraction", None)
    frac = None if grid is None else np.array([grid(v) for v in vec.T])
    return LinearModes(omega=lam.imag.copy(), shapes=vec, eigenvalues=lam, unstable=unstable,
                       omega_undamped=_undamped(m, c, k, lam.size, rtol),
                       damping_ratio=-lam.real / np.abs(lam), grid_scale=frac)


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


@threads.managed
def coupled_mode(system: System, mode: int = 1, ref_dof: int | None = None,
                 tol: float = 1e-12, max_iter: int = 30,
                 start: tuple[float, np.ndarray] | None = None
                 ) -> tuple[float, float, np.ndarray]:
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
    with the added mass :math:`-\mathrm{Re}\,Z_1(\omega)/\omega^2` (the ``mode``-th
    frequency of each pass), or from ``start = (omega, phi)`` (e.g. a physically
    identified mode, :func:`string_mode`), then Newton with the exact
    :math:`\partial Z_1/\partial\omega`. From a given start, the result must stay
    that mode (positive frequency within 25 %, shape overlap >= 0.9), else
    :class:`NoSolutionError`.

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
    if start is not None:
        omega = float(start[0])
        phi0 = np.asarray(start[1], dtype=complex)
        if ref_dof is None and abs(phi0[r]) < 0.1 * np.max(np.abs(phi0)):
            r = int(np.argmax(np.abs(phi0)))
        phi = phi0 / phi0[r]
    for _ in range(6 if start is None else 0):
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
        # relative to the forces of this mode: ||K|| would be set by the longitudinal
        # stiffness EA/h (about 1e3 times the transverse one) and accept a poor start
        scale = max(np.linalg.norm(k @ phi), omega**2 * np.linalg.norm(m @ phi))
        if np.linalg.norm(res) <= tol * scale:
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
        raise NoSolutionError(f"the coupled linear mode {mode} did not converge in {max_iter} "
                              "Newton steps")
    if start is not None:
        ref = np.asarray(start[1], dtype=complex)
        mac = abs(np.vdot(ref, phi)) / (np.linalg.norm(ref) * np.linalg.norm(phi))
        if not (omega > 0.0 and abs(omega - start[0]) <= 0.25 * start[0] and mac >= 0.9):
            raise NoSolutionError(
                f"the coupled linear mode {mode} left its start (omega {start[0]:.6g} -> "
                f"{omega:.6g} rad/s, shape overlap {mac:.3f}): no real-frequency mode there")
    return float(omega), float(xi), phi


# -- identifying the physical mode of a moving string at any speed ----------------------------

#: A transverse mode with more than this share of its energy at grid-scale wavenumbers
#: (the upper half of the mesh's sine spectrum) is a discretisation artefact.
GRID_SCALE_LIMIT = 0.25
#: ``|1 - V^2|`` below which the speed counts as critical (every linear frequency is 0).
CRITICAL_TOL = 1e-6
#: Supercritical modes are numbered at ``V = 1 + SUPERCRITICAL_START`` and followed in V.
SUPERCRITICAL_START = 1e-3
#: Relative change of the FE frequency from the continuum one above which a warning is
#: issued (the mesh does not resolve the mode).
FE_ERROR_WARN = 0.10


class PoorlyResolvedModeWarning(ContbandWarning):
    """The FE frequency of a mode differs much from the continuum value: refine the mesh."""


class ModeTrack(NamedTuple):
    """Result of :func:`follow_mode`: one neutral mode followed in a parameter.

    Attributes
    ----------
    values : numpy.ndarray
        Accepted parameter values, from ``start`` towards ``target``.
    eigenvalues : numpy.ndarray
        The tracked eigenvalue :math:`\\lambda = i\\omega` at those values (rad/s).
    shape : numpy.ndarray
        Complex shape at the last accepted value (unit 2-norm).
    reached : bool
        True if the mode stayed neutral up to ``target``.
    end : float
        Last accepted value (``target`` if reached).
    reason : str
        Why the track stopped before ``target`` ("" if reached), with the evidence.
    partner : numpy.ndarray or None
        At a collision, the shape of the other mode (e.g. to tell a grid-scale FE mode).
    """

    values: np.ndarray
    eigenvalues: np.ndarray
    shape: np.ndarray
    reached: bool
    end: float
    reason: str
    partner: np.ndarray | None = None


#: Largest transverse DOF count for which a tracking step uses the dense eigensolver.
DENSE_LIMIT = 200


def _neutral_modes(m, c, k, rtol: float, near: complex | None = None, count: int = 8):
    """Eigenpairs with ``Im lambda >= 0`` of ``lambda^2 M + lambda C + K`` and a mask.

    ``neutral``: ``Im lambda > 0`` and purely imaginary (undamped: a periodic mode) or
    not growing (damped ``C``: a decaying mode, periodic under EPMC damping).
    Shapes are the displacement parts, unit 2-norm. With ``near`` (and more than
    :data:`DENSE_LIMIT` DOFs) only the ``count`` eigenvalues nearest to it are computed
    (shift-invert Arnoldi on the companion pencil), which is what a tracking step needs;
    below that the dense QZ is cheaper (measured, 47 DOFs: 7 ms against 0.34 s for the
    Arnoldi iteration, which needs about 140 products per call here).
    """
    n = m.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m]])
    if near is None or n <= DENSE_LIMIT:
        lam, vec = sla.eig(a, b)
        ok = np.isfinite(lam)
        lam, vec = lam[ok], vec[:n, ok]
        tol = rtol * (np.max(np.abs(lam)) if lam.size else 1.0)
    else:
        import scipy.sparse.linalg as spla

        lu = sla.lu_factor(a - near * b)
        op = spla.LinearOperator((2 * n, 2 * n), dtype=complex,
                                 matvec=lambda x: sla.lu_solve(lu, b @ x))
        mu, vec = spla.eigs(op, k=min(count, 2 * n - 2), which="LM")
        lam = near + 1.0 / mu
        vec = vec[:n]
        tol = 1e-7 * max(np.max(np.abs(lam)), abs(near))
    keep = lam.imag >= -tol
    lam, vec = lam[keep], vec[:, keep]
    vec = vec / np.linalg.norm(vec, axis=0)
    undamped = np.allclose(c, -c.T, atol=1e-14 * max(1.0, np.abs(c).max()))
    decays = np.abs(lam.real) <= tol if undamped else lam.real <= tol
    neutral = decays & (lam.imag > tol)
    return lam, vec, neutral


@threads.managed
def follow_mode(matrices, start: float, target: float, mode: int, *, max_step: float = 0.02,
                min_step: float = 1e-5, rtol: float = 1e-8, match: float = 0.98,
                distinct: float = 0.9, scale: float = 1.0, record=None) -> ModeTrack:
    r"""Follow a neutral mode of :math:`(\lambda^2M + \lambda C + K)\varphi = 0` in a parameter.

    At ``start`` the mode is the ``mode``-th neutral eigenpair by ascending frequency.
    Each step recomputes all eigenpairs and takes the one whose shape overlaps the previous
    shape most, :math:`|\varphi_{new}^H\varphi_{old}| \ge` ``match`` with every other
    overlap below ``distinct`` (otherwise the step is halved: near a collision two
    shapes become parallel). The track stops where the followed eigenvalue leaves the
    imaginary axis (flutter or divergence: no periodic free vibration of that mode) or two
    modes collide, located to ``min_step``.

    Parameters
    ----------
    matrices
        ``value -> (M, C, K)``, dense arrays (e.g. the transverse block of a string at
        transport speed ``value``).
    start, target
        Parameter interval.
    mode
        1-based index among the neutral modes at ``start``.
    scale
        Frequency unit of the messages (e.g. :math:`\omega_{l0}`, so that they quote F).
    record
        Optional ``record(value, lam, shape)``, called at every accepted value.

    Returns
    -------
    ModeTrack
    """
    lam, vec, neu = _neutral_modes(*matrices(start), rtol)
    cand = np.flatnonzero(neu)
    cand = cand[np.argsort(lam[cand].imag)]
    if cand.size < mode:
        raise NoSolutionError(f"mode {mode} does not exist at {start:g}: only {cand.size} "
                              "neutral (periodic) linear modes")
    j = cand[mode - 1]
    v, cur_lam, cur_vec = float(start), lam[j], vec[:, j]
    values, eigs = [v], [cur_lam]
    if record is not None:
        record(v, cur_lam, cur_vec)
    sign = 1.0 if target >= start else -1.0
    step = min(max_step, abs(target - start))
    reason, partner = "", None
    while abs(target - v) > 0.0:
        vn = target if abs(target - v) <= step else v + sign * step
        guess = eigs[-1] if len(eigs) < 2 else eigs[-1] + (eigs[-1] - eigs[-2]) * (
            (vn - v) / (values[-1] - values[-2]))
        lam, vec, neu = _neutral_modes(*matrices(vn), rtol, near=guess)
        mac = np.abs(vec.conj().T @ cur_vec)
        order = np.argsort(mac)[::-1]
        best = order[0]
        second = mac[order[1]] if order.size > 1 else 0.0
        if mac[best] >= match and second < distinct and neu[best]:
            v, cur_lam, cur_vec = vn, lam[best], vec[:, best]
            values.append(v)
            eigs.append(cur_lam)
            if record is not None:
                record(v, cur_lam, cur_vec)
            step = min(1.5 * step, max_step)
            continue
        if step > min_step:
            step *= 0.5
            continue
        if mac[best] >= match and second < distinct:
            z = lam[best] / scale
            reason = (f"at {vn:.5g} its eigenvalue leaves the imaginary axis (lambda = "
                      f"{z.real:.3g}{z.imag:+.3g}i in frequency units): "
                      + ("divergence" if abs(z.imag) < abs(z.real) else "flutter"))
        else:
            other = lam[order[1]] / scale if order.size > 1 else np.nan
            partner = vec[:, order[1]] if order.size > 1 else None
            reason = (f"there it collides with another mode (frequencies "
                      f"{cur_lam.imag / scale:.4g} and {other.imag:.4g}, shapes parallel to "
                      f"{second:.3f}) and the pair becomes a flutter pair")
        break
    return ModeTrack(values=np.array(values), eigenvalues=np.array(eigs), shape=cur_vec,
                     reached=not reason, end=v, reason=reason, partner=partner)


def _resolution(string) -> str:
    """``"n_elements = 12"`` or ``"n_modes = 15"``: what sets a string model's resolution."""
    for name in ("n_elements", "n_modes"):
        if name in string.p:
            return f"{name} = {string.p[name]}"
    return "its discretization"


@threads.managed
def string_mode(string, mode: int = 1, added_mass: np.ndarray | None = None,
                label: str | None = None, return_eigenvalue: bool = False):
    r"""Physical linear transverse mode ``mode`` of a moving string at any speed.

    The transverse block of :math:`(\lambda^2(M + M_a) + \lambda G + K)\varphi = 0`
    (``added_mass`` :math:`M_a`, e.g. the incompressible air, in the string's DOF layout)
    is solved and the mode identified physically:

    * :math:`|1 - V^2| \le` :data:`CRITICAL_TOL`: every linear frequency
      :math:`n|1 - V^2|` is zero (the transverse stiffness :math:`T_0(1-V^2)` vanishes);
      :class:`NoSolutionError`.
    * :math:`V < 1`: the ``mode``-th neutral mode by ascending frequency (the
      subcritical string is gyroscopically conservative with :math:`K > 0`: all modes are
      neutral and keep their order).
    * :math:`V > 1`: the FE string has spurious grid-scale flutter and divergence modes
      there, and with air the physical modes may lose their real frequency too. The mode
      is numbered at :math:`V = 1 +` :data:`SUPERCRITICAL_START`, where
      :math:`F_n \approx n|1 - V^2|`, and followed in V (:func:`follow_mode`); if it
      stops being neutral before V, :class:`NoSolutionError` says where and why.

    A mode whose transverse energy lies mostly at grid scale
    (``string.grid_scale_fraction`` > :data:`GRID_SCALE_LIMIT`) is refused; a vacuum
    mode whose FE frequency is more than :data:`FE_ERROR_WARN` off the continuum
    :math:`n|1-V^2|` gets a :class:`PoorlyResolvedModeWarning`.

    Returns
    -------
    omega : float
        Frequency (rad/s).
    phi : numpy.ndarray
        Complex shape on all string DOFs (u part zero: u and w decouple linearly).
    lam : complex
        Only with ``return_eigenvalue``: the eigenvalue :math:`\lambda` (rad/s; its real
        part is the decay rate with damping).
    """
    if int(mode) != mode or mode < 1:
        raise ParameterError(f"mode must be an integer >= 1, got {mode!r}")
    label = label or f"'{string.name}'"
    vel = float(string.p["velocity"])
    if abs(1.0 - vel * vel) <= CRITICAL_TOL:
        raise NoSolutionError(
            f"velocity = {vel:g} is the critical speed: the transverse stiffness "
            "T0 (1 - V^2) vanishes and every linear frequency n |1 - V^2| is 0, so no free "
            "vibration starts from a linear mode (choose velocity != 1)")
    w = np.asarray(string.w_dofs)
    ma = None if added_mass is None else np.asarray(added_mass)[np.ix_(w, w)]

    def matrices(v, conservative=True):
        s = string if v == vel else string.with_params(velocity=v)
        m, c, k = (a[np.ix_(w, w)] for a in (s.mass(), s.damping(), s.stiffness()))
        # identify on the conservative part (G, the skew part of C): damping can make
        # supercritical modes overdamped or growing (Kelvin-Tait-Chetaev)
        c = 0.5 * (c - c.T) if conservative else c
        return (m if ma is None else m + ma), c, k

    start = vel if vel < 1.0 or vel <= 1.0 + SUPERCRITICAL_START else 1.0 + SUPERCRITICAL_START
    track = follow_mode(matrices, start, vel, mode, scale=string.omega_l0)
    if not track.reached:
        om0 = track.eigenvalues[0].imag / string.omega_l0
        om1 = track.eigenvalues[-1].imag / string.omega_l0
        why = track.reason
        if track.partner is not None:
            full = np.zeros((string.n_dof, 2), dtype=complex)
            full[w] = np.column_stack([track.shape, track.partner])
            g_self, g_other = (string.grid_scale_fraction(f) for f in full.T)
            if max(g_self, g_other) > GRID_SCALE_LIMIT:
                why += (f"; the partner is a grid-scale FE mode ({100 * g_other:.0f} % of its "
                        f"energy above half the mesh wavenumber; mode {mode}: "
                        f"{100 * g_self:.0f} %), so this end is set by the mesh "
                        f"({_resolution(string)}): refine it to follow the "
                        "mode further")
        raise NoSolutionError(
            f"no periodic free vibration of linear mode {mode} of {label} at velocity = "
            f"{vel:g}: followed from V = {start:g} (F = {om0:.4g}), it stays neutral up to "
            f"V = {track.end:.5g} (F = {om1:.4g}); {why}")
    lam, shape = track.eigenvalues[-1], track.shape
    m, c, k = matrices(vel, conservative=False)
    if not np.allclose(c, -c.T, atol=1e-14 * max(1.0, np.abs(c).max())):
        dl, dv, _ = _neutral_modes(m, c, k, 1e-8, near=lam)
        j = int(np.argmax(np.abs(dv.conj().T @ shape)))
        if dl[j].imag <= 1e-8 * abs(dl[j]):
            raise NoSolutionError(
                f"linear mode {mode} of {label} at velocity = {vel:g} is overdamped with "
                f"damping = {string.p['damping']:g} (lambda = {dl[j] / string.omega_l0:.4g} "
                "omega_l0): no free oscillation starts from it")
        lam, shape = dl[j], dv[:, j]
    omega = float(lam.imag)
    phi = np.zeros(string.n_dof, dtype=complex)
    phi[w] = shape
    phi /= phi[np.argmax(np.abs(phi))]
    frac = string.grid_scale_fraction(phi)
    if frac > GRID_SCALE_LIMIT:
        raise NoSolutionError(
            f"linear mode {mode} of {label} at velocity = {vel:g} (F = "
            f"{omega / string.omega_l0:.4g}) is a grid-scale FE mode ({100 * frac:.0f} % of "
            f"its energy above half the mesh wavenumber), not a mode of the continuum; "
            f"refine the discretization (now {_resolution(string)})")
    if added_mass is None:
        exact = mode * abs(1.0 - vel * vel)
        err = omega / string.omega_l0 / exact - 1.0
        if abs(err) > FE_ERROR_WARN:
            warnings.warn(
                f"FE frequency of mode {mode} at V = {vel:g} is {100 * err:+.0f} % off the "
                f"continuum n|1 - V^2| = {exact:.4g} ({_resolution(string)}): "
                "refine the mesh", PoorlyResolvedModeWarning, stacklevel=2)
    return (omega, phi, complex(lam)) if return_eigenvalue else (omega, phi)
