r"""Linear modal analysis on matrices: the quadratic eigenproblem of :math:`M, C, K`.

:math:`(\lambda^2 M + \lambda C + K)\varphi = 0` in first-order companion form, on plain
arrays: the modes of a system (:func:`quadratic_modes`, used by
:meth:`contband.systems._base.System.linear_mode` and
:func:`contband.systems.linear.linear_modes`), the neutral (periodic) eigenpairs near a
guess (:func:`neutral_modes`) and one neutral mode followed in a parameter
(:func:`follow_mode`). Nothing here knows a model: it sits below
:class:`~contband.systems._base.System`.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from contband._core import threads
from contband._core.errors import NoSolutionError
from contband._core.symmetric import start_vector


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
        (:meth:`~contband.systems.string.vacuum.VacuumString.grid_scale_fraction`); above
        :data:`contband.systems.linear.GRID_SCALE_LIMIT` the mode is a discretisation
        artefact, not a mode of the continuum. ``None`` for systems without a spatial grid.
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
def quadratic_modes(m, c, k, n_modes: int = 6, rtol: float = 1e-8,
                    grid_scale=None) -> LinearModes:
    r"""Frequencies and complex modes of :math:`M\ddot q + C\dot q + Kq = 0` (dense arrays).

    The eigenproblem, its companion form and the separation of unstable eigenvalues are
    described in :func:`contband.systems.linear.linear_modes`, which checks its input and
    calls this. ``grid_scale`` is an optional ``shape -> share of grid-scale energy``
    (a string's ``grid_scale_fraction``) for :attr:`LinearModes.grid_scale`.
    """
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
    frac = None if grid_scale is None else np.array([grid_scale(v) for v in vec.T])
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


#: Largest transverse DOF count for which a tracking step uses the dense eigensolver
#: (:func:`neutral_modes` with ``near``); above it, shift-invert Arnoldi. Measured on
#: whole tracks (CPU time, one BLAS thread, load 4.7; ``studies/benchmarks/
#: bench_mode_tracking.py --tracks``; one step alone is no guide), Arnoldi / dense on 63,
#: 95, 127 DOFs: the rotating-wave branch of the band in air 1.80, 0.92, 0.65 (ARPACK
#: needs more products with the air's added mass), in vacuum 1.29, 0.53, 0.44, and mode 2
#: followed to V = 2 in vacuum 1.18, 0.71, 0.56. The crossover is between 63 and 95 DOFs.
DENSE_LIMIT = 80
#: Lanczos vectors of a shift-invert Arnoldi step (at least ``2 count + 1``).
NCV = 40


def neutral_modes(m, c, k, rtol: float, near: complex | None = None, count: int = 8):
    """Eigenpairs with ``Im lambda >= 0`` of ``lambda^2 M + lambda C + K`` and a mask.

    ``neutral``: ``Im lambda > 0`` and purely imaginary (undamped: a periodic mode) or
    not growing (damped ``C``: a decaying mode, periodic under EPMC damping).
    Shapes are the displacement parts, unit 2-norm. Without ``near`` every eigenpair is
    returned (dense QZ with eigenvectors: the start of a track). With ``near`` only the
    ``count`` eigenpairs nearest to it are returned, which is what a tracking step needs:
    up to :data:`DENSE_LIMIT` DOFs all eigenvalues are computed without eigenvectors
    (:func:`companion_eigenvalues`), the ``count`` nearest ones among those with
    ``Im lambda >= 0`` are kept and their shapes are the null vectors of the
    :math:`n \\times n` quadratic :math:`Q(\\lambda)` by inverse iteration
    (:func:`null_vectors`); above it shift-invert Arnoldi on the companion pencil finds the
    ``count`` nearest eigenvalues (of either sign of ``Im lambda``; the dense step if
    ARPACK does not converge).
    """
    n = m.shape[0]
    if near is not None and n <= DENSE_LIMIT:
        return _dense_nearest(m, c, k, rtol, near, count)
    if near is None:
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
        b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m]])
        lam, vec = sla.eig(a, b)
        ok = np.isfinite(lam)
        lam, vec = lam[ok], vec[:n, ok]
        tol = rtol * (np.max(np.abs(lam)) if lam.size else 1.0)
    else:
        import scipy.sparse.linalg as spla

        try:
            lam, vec = _shift_invert(m, c, k, complex(near), count)
        except spla.ArpackNoConvergence:  # rare: the dense path is exact, only slower
            return _dense_nearest(m, c, k, rtol, near, count)
        tol = 1e-7 * max(np.max(np.abs(lam)), abs(near))
    keep = lam.imag >= -tol
    lam, vec = lam[keep], vec[:, keep]
    vec = vec / np.linalg.norm(vec, axis=0)
    return lam, vec, _neutral(c, lam, tol)


def _dense_nearest(m, c, k, rtol: float, near: complex, count: int):
    """The dense tracking step of :func:`neutral_modes`."""
    lam = companion_eigenvalues(m, c, k)
    lam = lam[np.isfinite(lam)]
    tol = rtol * (np.max(np.abs(lam)) if lam.size else 1.0)
    lam = lam[lam.imag >= -tol]
    lam = lam[np.argsort(np.abs(lam - near), kind="stable")[:count]]
    return lam, null_vectors(m, c, k, lam), _neutral(c, lam, tol)


def _shift_invert(m, c, k, sigma: complex, count: int):
    r"""The ``count`` eigenpairs nearest ``sigma``: shift-invert Arnoldi (ARPACK).

    The operator :math:`(A - \sigma B)^{-1}B` of the companion pencil is applied with the
    LU of the :math:`n \times n` :math:`Q(\sigma)`: for :math:`x = (x_1, x_2)`,
    :math:`z_1 = -Q(\sigma)^{-1}(Mx_2 + (C + \sigma M)x_1)`, :math:`z_2 = x_1 + \sigma z_1`
    (an eighth of the work of the :math:`2n \times 2n` LU). Returns the eigenvalues and
    the displacement parts of the eigenvectors.
    """
    import scipy.sparse.linalg as spla

    n = m.shape[0]
    lu = sla.lu_factor((sigma * sigma) * m + sigma * c + k, check_finite=False)
    cs = c + sigma * m

    def apply(x):
        z1 = -sla.lu_solve(lu, m @ x[n:] + cs @ x[:n], check_finite=False)
        return np.concatenate([z1, x[:n] + sigma * z1])

    op = spla.LinearOperator((2 * n, 2 * n), dtype=complex, matvec=apply)
    nev = min(count, 2 * n - 2)
    # NCV = 40 Lanczos vectors rather than ARPACK's 2k + 1 = 17: the band in air's
    # rotating-wave branch (96 elements) took 76 products per step instead of 170 (with 12:
    # no convergence); a fixed start vector: ARPACK's default is random (a process-wide
    # generator)
    mu, vec = spla.eigs(op, k=nev, which="LM", ncv=min(2 * n - 1, max(2 * nev + 1, NCV)),
                        v0=start_vector(2 * n).astype(complex))
    return sigma + 1.0 / mu, vec[:n]


def _neutral(c, lam, tol):
    """The neutral mask of :func:`neutral_modes` (``c`` skew: undamped)."""
    undamped = np.allclose(c, -c.T, atol=1e-14 * max(1.0, np.abs(c).max()))
    decays = np.abs(lam.real) <= tol if undamped else lam.real <= tol
    return decays & (lam.imag > tol)


def companion_eigenvalues(m, c, k) -> np.ndarray:
    r"""All :math:`2n` eigenvalues of :math:`\lambda^2M + \lambda C + K`, no eigenvectors.

    With :math:`M = LL^T` symmetric positive definite the pencil is the standard problem
    of :math:`[[0, I], [-L^{-1}KL^{-T}, -L^{-1}CL^{-T}]]` (congruence keeps :math:`K`
    symmetric and the gyroscopic part of :math:`C` skew), solved by the unsymmetric QR
    algorithm (``scipy.linalg.eigvals``; with the 8 shapes of a tracking step 0.31 of the
    time of the QZ with eigenvectors at 95 DOFs, 0.23 at 191:
    ``studies/benchmarks/bench_mode_tracking.py``). Any other :math:`M` (singular:
    infinite eigenvalues, or not symmetric) goes to the QZ of the pencil without
    eigenvectors.
    """
    n = m.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    chol = None
    if np.abs(m - m.T).max(initial=0.0) <= 1e-13 * np.abs(m).max(initial=0.0):
        try:
            chol = sla.cholesky(m, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            chol = None
    if chol is None:
        return sla.eig(np.block([[zero, eye], [-k, -c]]),
                       np.block([[eye, zero], [zero, m]]), right=False)

    def congruent(x):
        """:math:`L^{-1}XL^{-T}`."""
        y = sla.solve_triangular(chol, x, lower=True, check_finite=False)
        return sla.solve_triangular(chol, y.T, lower=True, check_finite=False).T

    a = np.block([[zero, eye], [-congruent(k), -congruent(c)]])
    return sla.eigvals(a, overwrite_a=True, check_finite=False)


def null_vectors(m, c, k, lam: np.ndarray, steps: int = 3) -> np.ndarray:
    r"""Unit null vectors of :math:`Q(\lambda) = \lambda^2M + \lambda C + K` at eigenvalues.

    One column per entry of ``lam``, by inverse iteration with the LU of the
    :math:`n \times n` :math:`Q(\lambda)` (a pivot below :math:`\varepsilon\|Q\|_F` is
    raised to it, as LAPACK's ``xLAEIN`` does): the eigenvalue is accurate to rounding, so
    one solve gives the eigenvector to rounding relative to the distance of the next
    eigenvalue; the iteration stops when the residual :math:`\|Qx\| \le 10n\varepsilon
    \|Q\|_F` (at most ``steps`` solves). The start is a fixed generic vector; for an
    eigenvalue within :math:`10^{-8}|\lambda|` of an earlier entry the earlier shapes are
    projected out of it, so that a semisimple multiple eigenvalue gets independent shapes
    (a defective one still gives its single eigenvector).
    """
    n = m.shape[0]
    out = np.empty((n, lam.size), complex)
    if not lam.size:
        return out
    eps = np.finfo(float).eps
    start = start_vector(n).astype(complex)
    m, c, k = (np.asarray(x, dtype=complex) for x in (m, c, k))
    getrf, getrs = sla.get_lapack_funcs(("getrf", "getrs"), (m,))
    for i, z in enumerate(lam):
        q = (z * z) * m + z * c + k
        qnorm = float(np.linalg.norm(q)) or 1.0
        lu, piv, _ = getrf(q, overwrite_a=True)
        diag = np.abs(lu.diagonal())
        small = np.flatnonzero(diag <= eps * qnorm)
        lu[small, small] = eps * qnorm
        x = start
        mates = out[:, :i][:, np.abs(lam[:i] - z) <= 1e-8 * abs(z)]
        if mates.shape[1]:
            basis = np.linalg.qr(mates)[0]
            x = x - basis @ (basis.conj().T @ x)
        x = x / np.linalg.norm(x)
        for _ in range(steps):
            y, _ = getrs(lu, piv, x)
            grow = float(np.linalg.norm(y))
            x = y / grow
            if grow * 10.0 * n * eps * qnorm >= 1.0:
                break
        out[:, i] = x
    return out


@threads.managed
def follow_mode(matrices, start: float, target: float, mode: int, *, max_step: float = 0.02,
                min_step: float = 1e-5, rtol: float = 1e-8, match: float = 0.98,
                distinct: float = 0.9, scale: float = 1.0, record=None) -> ModeTrack:
    r"""Follow a neutral mode of :math:`(\lambda^2M + \lambda C + K)\varphi = 0` in a parameter.

    At ``start`` the mode is the ``mode``-th neutral eigenpair by ascending frequency.
    Each step computes the eigenpairs nearest to the eigenvalue extrapolated from the last
    two (:func:`neutral_modes` with ``near``: the continuation of the mode and any
    collision partner are among them, since colliding eigenvalues meet; on the rotating-wave
    and supercritical string tracks no eigenpair outside the 8 nearest overlapped the
    tracked shape by more than 0.66) and takes the one whose shape overlaps the previous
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
    lam, vec, neu = neutral_modes(*matrices(start), rtol)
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
        lam, vec, neu = neutral_modes(*matrices(vn), rtol, near=guess)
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
