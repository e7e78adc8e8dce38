"""Linear analysis of a system: natural frequencies, complex modes, a moving string's modes.

:func:`linear_modes` (any :class:`~contband.systems._base.System`: its ``M, C, K``),
:func:`coupled_mode` (a system with a frequency-dependent harmonic operator: the EPMC
form) and :func:`string_mode` (the physical mode of a moving string at any speed). The
eigenproblems on plain matrices are in :mod:`contband.systems.modal`, below ``System``.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla

from contband._core import checks, threads
from contband._core.errors import ContbandWarning, NoSolutionError, ParameterError
from contband.systems._base import System
from contband.systems.modal import (  # noqa: F401 - re-exported (their old home)
    DENSE_LIMIT,
    ComplexFrequencyWarning,
    LinearModes,
    ModeTrack,
    follow_mode,
    neutral_modes,
    quadratic_modes,
)

#: Most Newton iterations of the nonlinear linear-mode solves (``max_iter``).
MAX_ITER = 1000
#: Modes :func:`linear_modes` returns without ``n_modes`` (fewer for a smaller model).
DEFAULT_MODES = 6


def check_n_modes(n_modes, system: System, default: int = DEFAULT_MODES,
                  name: str = "n_modes") -> int:
    """``n_modes`` checked against the model's DOFs (it has no more modes); ``None``: the default.

    The default is ``default`` or the model's DOFs if fewer; a count above the DOFs is
    refused with the range, never capped without a word.
    """
    n_dof = int(system.n_dof)
    if n_modes is None:
        return min(default, n_dof)
    if isinstance(n_modes, (int, np.integer)) and not isinstance(n_modes, bool) \
            and n_modes > n_dof >= 1:
        raise ParameterError(f"{name} must be an integer >= 1 and <= {n_dof} (model "
                             f"'{system.name}' has {n_dof} DOFs), got {n_modes}")
    return checks.integer(name, n_modes, 1, n_dof)


@threads.managed
def linear_modes(system: System, n_modes: int | None = None,
                 rtol: float = 1e-8) -> LinearModes:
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
        Number of lowest positive frequencies to return, from 1 to the model's DOFs
        (default :data:`DEFAULT_MODES`, or the DOFs if fewer); fewer are returned only
        where fewer oscillate (overdamped or unstable eigenvalues).
    rtol
        Relative tolerance (w.r.t. :math:`\max|\lambda|`) below which a real or
        imaginary part is considered zero.

    Returns
    -------
    LinearModes
        Frequencies (rad/s, ascending), complex shapes and eigenvalues.
    """
    checks.instance("system", system, System, "a contband System")
    n_modes = check_n_modes(n_modes, system)
    rtol = checks.number("rtol", rtol, positive=True, hi=0.1)
    return quadratic_modes(system.mass(), system.damping(), system.stiffness(), n_modes,
                           rtol, getattr(system, "grid_scale_fraction", None))



def frequency_ratios(system: System, n_modes: int | None = None) -> np.ndarray:
    r"""Non-dimensional frequencies :math:`F_n = \omega_n/\omega_{l0}` of a string model.

    Parameters
    ----------
    system
        A system with an ``omega_l0`` attribute (e.g.
        :class:`~contband.systems.string.vacuum.VacuumString`).
    n_modes
        Number of modes (as :func:`linear_modes`).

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
    :class:`NoSolutionError`. ``mode`` is 1 to the DOFs, ``ref_dof`` 0 to the DOFs - 1,
    ``tol`` in (0, 1) and ``max_iter`` 1 to :data:`MAX_ITER`.

    Returns
    -------
    omega, xi : float
    phi : numpy.ndarray
        Complex shape with :math:`\varphi_r = 1` (``r``: ``ref_dof``, else the system's
        amplitude DOF, or the largest component if that DOF is near a node of the mode).
    """
    checks.instance("system", system, System, "a contband System")
    mode = checks.integer("mode", mode, 1, system.n_dof)
    ref_dof = checks.optional(checks.integer, "ref_dof", ref_dof, 0, system.n_dof - 1)
    tol = checks.tolerance("tol", tol)
    max_iter = checks.integer("max_iter", max_iter, 1, MAX_ITER)
    m, c, k = (np.asarray(a.toarray() if hasattr(a, "toarray") else a, dtype=float)
               for a in (system.mass(), system.damping(), system.stiffness()))
    n = m.shape[0]

    def zop(w):
        op = system.harmonic_operator(1, w)
        if op is None:
            return np.zeros((n, n), complex), np.zeros((n, n), complex)
        z, dz = op
        return np.asarray(z, dtype=complex), np.asarray(dz, dtype=complex)

    r = system.amplitude_dof() if ref_dof is None else ref_dof
    omega, phi, r = _coupled_start((m, c, k), zop, mode, r, ref_dof is None, start)
    me = system.epmc_matrix()
    me = np.asarray(me.toarray() if hasattr(me, "toarray") else me, dtype=float)
    omega, xi, phi = _epmc_newton((m, c, k, me), zop, omega, phi, r, mode, tol, max_iter)
    if start is not None:
        ref = np.asarray(start[1], dtype=complex)
        mac = abs(np.vdot(ref, phi)) / (np.linalg.norm(ref) * np.linalg.norm(phi))
        if not (omega > 0.0 and abs(omega - start[0]) <= 0.25 * start[0] and mac >= 0.9):
            raise NoSolutionError(
                f"the coupled linear mode {mode} left its start (omega {start[0]:.6g} -> "
                f"{omega:.6g} rad/s, shape overlap {mac:.3f}): no real-frequency mode there")
    return float(omega), float(xi), phi


def _coupled_start(mck, zop, mode: int, r: int, free_ref: bool, start):
    r"""Start ``(omega, phi, r)`` of :func:`coupled_mode`: ``start``, or added-mass passes.

    Each pass solves the QEP with the added mass :math:`-\mathrm{Re}\,Z_1(\omega)/\omega^2`
    at the current frequency estimate and takes its ``mode``-th frequency; ``r`` moves to
    the largest component when the default reference DOF (``free_ref``) is near a node.
    """
    m, c, k = mck
    n = m.shape[0]
    omega = None
    if start is not None:
        omega = float(start[0])
        phi0 = np.asarray(start[1], dtype=complex)
        if free_ref and abs(phi0[r]) < 0.1 * np.max(np.abs(phi0)):
            r = int(np.argmax(np.abs(phi0)))
        return omega, phi0 / phi0[r], r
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
        if free_ref and abs(vec[r, j]) < 0.1 * np.max(np.abs(vec[:, j])):
            r = int(np.argmax(np.abs(vec[:, j])))  # the default DOF is near a node
        phi = vec[:, j] / vec[r, j]
        if omega is not None and abs(omega_new - omega) < 1e-6 * omega_new:
            omega = omega_new
            break
        omega = omega_new
    return omega, phi, r


def _epmc_newton(mcke, zop, omega: float, phi, r: int, mode: int, tol: float,
                 max_iter: int):
    r"""Newton of :func:`coupled_mode` on :math:`(\varphi_{free}, \omega, \xi)`.

    With the exact :math:`\partial Z_1/\partial\omega`; returns ``(omega, xi, phi)``.
    """
    m, c, k, me = mcke
    n = m.shape[0]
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
    return omega, xi, phi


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




def _resolution(string) -> str:
    """``"n_elements = 12"`` or ``"n_modes = 15"``: what sets a string model's resolution."""
    for name in ("n_elements", "n_modes"):
        if name in string.p:
            return f"{name} = {string.p[name]}"
    return "its discretization"


def _not_followed(string, mode: int, label: str, start: float, track,
                  w) -> NoSolutionError:
    """The error of :func:`string_mode` when ``track`` stopped before the string's speed."""
    vel = float(string.p["velocity"])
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
    return NoSolutionError(
        f"no periodic free vibration of linear mode {mode} of {label} at velocity = "
        f"{vel:g}: followed from V = {start:g} (F = {om0:.4g}), it stays neutral up to "
        f"V = {track.end:.5g} (F = {om1:.4g}); {why}")


def _check_resolved(string, mode: int, label: str, omega: float, phi, vacuum: bool) -> None:
    """Refuse a grid-scale mode; warn when a vacuum mode is far off the continuum's.

    The last checks of :func:`string_mode` on the mode it found.
    """
    vel = float(string.p["velocity"])
    frac = string.grid_scale_fraction(phi)
    if frac > GRID_SCALE_LIMIT:
        raise NoSolutionError(
            f"linear mode {mode} of {label} at velocity = {vel:g} (F = "
            f"{omega / string.omega_l0:.4g}) is a grid-scale FE mode ({100 * frac:.0f} % of "
            f"its energy above half the mesh wavenumber), not a mode of the continuum; "
            f"refine the discretization (now {_resolution(string)})")
    if vacuum:
        exact = mode * abs(1.0 - vel * vel)
        err = omega / string.omega_l0 / exact - 1.0
        if abs(err) > FE_ERROR_WARN:
            warnings.warn(
                f"FE frequency of mode {mode} at V = {vel:g} is {100 * err:+.0f} % off the "
                f"continuum n|1 - V^2| = {exact:.4g} ({_resolution(string)}): "
                "refine the mesh", PoorlyResolvedModeWarning, stacklevel=3)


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
        raise _not_followed(string, mode, label, start, track, w)
    lam, shape = track.eigenvalues[-1], track.shape
    m, c, k = matrices(vel, conservative=False)
    if not np.allclose(c, -c.T, atol=1e-14 * max(1.0, np.abs(c).max())):
        dl, dv, _ = neutral_modes(m, c, k, 1e-8, near=lam)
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
    _check_resolved(string, mode, label, omega, phi, added_mass is None)
    return (omega, phi, complex(lam)) if return_eigenvalue else (omega, phi)
