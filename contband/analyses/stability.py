r"""Floquet stability of harmonic-balance solutions by Hill's method.

A perturbation of a periodic solution is written as :math:`\delta q = e^{\lambda t}p(t)`
with :math:`p` periodic and expanded on the same Fourier basis as the solution.
Substituting into the linearised equation of motion gives the quadratic eigenproblem
(Peletan et al. 2013; Lazarus & Thomas 2010)

.. math::

    \left(\lambda^2 \Delta_2 + \lambda\Delta_1 + J_x\right) y = 0, \qquad
    \Delta_2 = I \otimes M, \qquad
    \Delta_1 = 2\omega\,(D \otimes M) + I \otimes C + \text{(velocity tangents)},

where :math:`J_x` is the HB Jacobian at the solution and :math:`D` the real
:math:`d/d\tau` operator. It has :math:`n(2H+1)` pairs of eigenvalues, copies of the
:math:`2n` Floquet exponents shifted by :math:`ik\omega`. The :math:`2n` physically meaningful
ones are selected by their eigenvectors ("eigenvector" criterion, after Lazarus &
Thomas: the copy whose eigenvector, written in the complex basis :math:`e^{ik\tau}`, is
centred on harmonic 0), or by smallest :math:`|\mathrm{Im}\,\lambda|` ("imaginary").
Multipliers are :math:`\mu = e^{\lambda T}`, :math:`T = 2\pi/\omega`; a solution is
asymptotically stable iff all :math:`|\mu| < 1`. Autonomous solutions (backbones) have
trivial multipliers at +1 (phase and, for conservative families, energy); they are
removed before classifying and their deviation from 1 is reported.

Systems with a condensed fluid operator (``decomposed``/``modal`` band) have no state
model of their own: their fluid term :math:`Z_k(\omega)` would be needed at the complex
frequencies :math:`k\omega - i\lambda`. :func:`floquet` then switches to the band's
state model in fluid modal coordinates
(:class:`~contband.systems.fluid.modal_state.ModalStateBand`, see
:func:`band_floquet`): exact for the ``modal`` formulation (its own modes), converging
with the number of modes for ``decomposed``. The ``full`` formulation keeps the
pressures as states and is handled directly.
"""

from __future__ import annotations

import dataclasses
import warnings
import weakref
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from contband._core import threads
from contband._core.errors import ContbandWarning, ParameterError
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.modal_state import ModalStateBand

#: Default distance from +1 beyond which removed "trivial" multipliers are reported.
TRIVIAL_TOL = 1e-3


@dataclass(frozen=True)
class Floquet:
    """Floquet exponents and multipliers of one periodic solution.

    Attributes
    ----------
    exponents
        The selected :math:`2n` exponents :math:`\\lambda` (trivial ones removed for
        autonomous solutions).
    multipliers
        :math:`\\mu = e^{\\lambda T}`.
    trivial
        Multipliers removed as trivial (autonomous solutions), else empty.
    n_unstable
        Number of multipliers with :math:`|\\mu| > 1 + \\text{tol}`.
    stable
        ``n_unstable == 0``.
    model
        The model Hill's method ran on when it is not the discretized system itself
        (e.g. ``"modal state model: 10 string DOFs + 20 fluid modes"``, or the part of
        a ``full`` band that is coupled to the string), else ``""``.
    uncoupled
        The multipliers (also in ``multipliers``) of linear DOF groups that nothing
        couples to, e.g. the pressure fields of a ``full`` band in the symmetry classes
        the band does not load: computed from their own time-invariant equation, not
        by Hill's method, and independent of the orbit.
    """

    exponents: np.ndarray
    multipliers: np.ndarray
    trivial: np.ndarray
    n_unstable: int
    stable: bool
    model: str = ""
    uncoupled: np.ndarray = dataclasses.field(default_factory=lambda: np.array([], complex))


def hill_matrices(hb: HarmonicBalance, x: np.ndarray, omega: float, xi: float = 0.0):
    """:math:`J_x, \\Delta_1, \\Delta_2` of Hill's quadratic eigenproblem (dense or sparse)."""
    sysm = hb.system
    if needs_state_model(hb, omega):
        raise ParameterError(
            "Hill's method needs a state model: the condensed fluid operator depends on the "
            "Floquet exponent; floquet() and band_floquet() switch to the modal state model")
    ev = hb.evaluate(x, omega, xi, jacobian=True)
    r = 2 * hb.n_harmonics + 1
    M, C, _, Me = hb.matrices
    D = hb.derivative_operator
    if sysm.is_nonlinear:
        X = hb.coefficients(x)
        q = hb.to_time(X)
        qd = omega * hb.to_time(D @ X)
        _, dfdqd = sysm.nonlinear_tangent(q, qd)
    else:
        dfdqd = None
    if sp.issparse(ev.jac_x):
        Ms, Cs = sp.csr_matrix(M), sp.csr_matrix(C) - xi * sp.csr_matrix(Me)
        d1 = (2.0 * omega * sp.kron(sp.csr_matrix(D), Ms) + sp.kron(sp.identity(r), Cs)).tocsr()
        d2 = sp.kron(sp.identity(r), Ms).tocsr()
    else:
        d1 = 2.0 * omega * np.kron(D, M) + np.kron(np.eye(r), C - xi * Me)
        d2 = np.kron(np.eye(r), M)
    if dfdqd is not None:
        extra = np.zeros((r * hb.n_dof, r * hb.n_dof)) if not sp.issparse(d1) else None
        if extra is not None:
            hb.add_tangent_blocks(extra, dfdqd)
            d1 = d1 + extra
        else:
            d1 = hb.add_tangent_blocks(d1.tocoo(), dfdqd).tocsr()
    return ev.jac_x, d1, d2


@threads.managed
def floquet(hb: HarmonicBalance, x: np.ndarray, omega: float, xi: float = 0.0, *,
            autonomous: bool = False, n_trivial: int | None = None,
            criterion: str = "eigenvector", tol: float = 1e-6,
            n_harmonics: int | None = None, n_modes: int | None = None,
            trivial_tol: float = TRIVIAL_TOL) -> Floquet:
    """Floquet multipliers of an HB solution by Hill's method.

    Parameters
    ----------
    hb, x, omega, xi
        The discretization and the solution (coefficients, frequency, EPMC damping).
    autonomous
        Free vibration: remove the trivial multipliers at +1.
    n_trivial
        How many to remove (default 2 for autonomous solutions: phase shift and the
        neighbouring member of the family of a conservative system).
    criterion
        ``"eigenvector"`` or ``"imaginary"`` (see the module docstring).
    tol
        A multiplier counts as unstable when :math:`|\\mu| > 1 + \\text{tol}`.
    n_harmonics
        Harmonics of the perturbation basis (default: those of ``hb``). The solution is
        zero-padded, which is exact; a larger basis converges the exponents of modes
        far from the base frequency (Hill's truncation), see docs/stability.md.
    n_modes
        Condensed fluid only: fluid modes of the state model (:func:`band_floquet`).
    trivial_tol
        Autonomous solutions: a :class:`~contband._core.errors.ContbandWarning` is
        issued when a multiplier removed as trivial is farther than this from +1.

    Warns
    -----
    ContbandWarning
        When Hill's method gives fewer than :math:`2n` distinct exponent classes (the
        missing ones are taken as repeated multipliers), and when the removed trivial
        multipliers are far from +1.

    Notes
    -----
    The linear DOF groups that nothing couples to (:func:`_uncoupled_groups`) are
    separated first, which is exact: their multipliers come from their own pencil and
    Hill's method runs on the coupled DOFs. For the ``full`` band these are the pressure
    fields of the symmetry classes that the band does not load, among them the constant
    pressure of a closed box; undamped, they lie on the unit circle to rounding, where
    a Hill eigenproblem 4 times larger would scatter them by the round-off of a
    non-normal eigensolver (measured 1e-5) and count some as unstable.
    """
    if criterion not in ("eigenvector", "imaginary"):
        raise ParameterError(f"criterion must be 'eigenvector' or 'imaginary', got {criterion!r}")
    if needs_state_model(hb, omega):
        return band_floquet(hb, x, omega, xi, n_modes=n_modes, autonomous=autonomous,
                            n_trivial=n_trivial, criterion=criterion, tol=tol,
                            n_harmonics=n_harmonics, trivial_tol=trivial_tol)
    if n_harmonics is not None and int(n_harmonics) != hb.n_harmonics:
        if n_harmonics < hb.n_harmonics:
            raise ParameterError(f"n_harmonics must be >= the solution's {hb.n_harmonics}, "
                                 f"got {n_harmonics}")
        x = HarmonicBalance.pad(x, hb.n_dof, int(n_harmonics))
        hb = hb.resize(int(n_harmonics))
    jac, d1, d2 = hill_matrices(hb, x, omega, xi)
    n = hb.n_dof
    period = 2.0 * np.pi / abs(omega)
    # linear DOF groups that nothing couples to (e.g. the pressure fields of the symmetry
    # classes the band does not load): time-invariant subsystems, whose exponents are
    # those of their own pencil; Hill's method runs on the rest
    free = _uncoupled_groups(hb)
    keep = np.arange(n) if not free else np.setdiff1d(np.arange(n), np.concatenate(free))
    rows = (np.arange(2 * hb.n_harmonics + 1)[:, None] * n + keep[None, :]).ravel()
    jac, d1, d2 = (_dense(a, rows) for a in (jac, d1, d2))
    nk = keep.size
    m = hb.matrices[0]
    m = m.toarray() if sp.issparse(m) else np.asarray(m, dtype=float)
    lam, vec = _companion_eig(jac, d1, d2, m[np.ix_(keep, keep)])
    ok = np.isfinite(lam)
    lam, vec = lam[ok], vec[:jac.shape[0], ok]
    if criterion == "imaginary":
        key = np.abs(lam.imag)
    else:
        # centred on the DOFs the time-varying tangent acts on: the harmonic content of
        # the linear DOFs follows theirs, and the choice must not depend on the
        # coordinates of the linear part (full, modal and state models of the band
        # differ only there)
        tangent = np.isin(keep, np.concatenate(hb.tangent_pattern))
        dofs = np.flatnonzero(tangent) if tangent.any() else None
        key = np.abs(_centroids(vec, hb.n_harmonics, nk, dofs))
    lam, n_repeated = _distinct_classes(lam[np.argsort(key, kind="stable")], abs(omega),
                                        2 * nk)
    if n_repeated:
        warnings.warn(
            f"Hill's method found {2 * nk - n_repeated} distinct Floquet exponents for "
            f"2n = {2 * nk}; the other {n_repeated} are taken as repeated multipliers "
            "(an exact internal resonance, or too few harmonics: raise n_harmonics)",
            ContbandWarning, stacklevel=2)
    mu = np.exp(lam * period)
    trivial = np.array([], dtype=complex)
    if autonomous:
        k = 2 if n_trivial is None else int(n_trivial)
        idx = np.argsort(np.abs(mu - 1.0))[:k]
        trivial = mu[idx]
        keep_idx = np.setdiff1d(np.arange(mu.size), idx)
        lam, mu = lam[keep_idx], mu[keep_idx]
        _check_trivial(trivial, trivial_tol)
    lti = [_lti_exponents(hb, g) for g in free]
    lam_free = np.concatenate(lti) if lti else np.array([], dtype=complex)
    mu_free = np.exp(lam_free * period)
    lam, mu = np.concatenate([lam, lam_free]), np.concatenate([mu, mu_free])
    order = np.argsort(-np.abs(mu), kind="stable")
    lam, mu = lam[order], mu[order]
    n_unst = int(np.count_nonzero(np.abs(mu) > 1.0 + tol))
    model = ""
    if free:
        sizes = ", ".join(str(g.size) for g in free)
        model = (f"Hill's method on {nk} of {n} DOFs; {n - nk} uncoupled linear DOFs "
                 f"(groups of {sizes}) from their own eigenproblem")
    return Floquet(lam, mu, trivial, n_unst, n_unst == 0, model, mu_free)


def _dense(a, rows: np.ndarray) -> np.ndarray:
    """Rows and columns ``rows`` of a dense or sparse matrix, dense."""
    if sp.issparse(a):
        return a.tocsr()[rows][:, rows].toarray()
    return np.asarray(a)[np.ix_(rows, rows)]


def _uncoupled_groups(hb: HarmonicBalance) -> list[np.ndarray]:
    r"""Linear DOF groups (:meth:`System.linear_dofs`) that are a system of their own.

    A group counts when no mass, damping, stiffness or EPMC entry couples it to another
    DOF, no excitation and no nonlinear force act on it, and no harmonic operator
    touches it beyond its static harmonic (the pressure gauge of the ``full`` band: it
    fixes the static solution and is not part of the dynamics). Its equation
    :math:`M_g\ddot p + C_g\dot p + K_gp = 0` does not depend on the orbit.
    """
    groups = hb.linear_groups()
    if not groups:
        return []
    n = hb.n_dof
    mats = [sp.csr_matrix(a) for a in hb.matrices]
    ops = hb.harmonic_operators_at(1.0) if hb.system.has_harmonic_operator else [None]
    if any(o is not None for o in ops[1:]):
        return []
    out = []
    for g in groups:
        inside = np.zeros(n, dtype=bool)
        inside[g] = True
        if any(np.isin(a, g).any() for a in hb.tangent_pattern):
            continue
        if np.any(hb.external_force()[:, g]):
            continue
        coupled = False
        for a in mats + ([sp.csr_matrix(ops[0][0])] if ops[0] is not None else []):
            c = a.tocoo()
            cross = (inside[c.row] != inside[c.col]) & (c.data != 0)
            if cross.any():
                coupled = True
                break
        if not coupled:
            out.append(np.asarray(g))
    return out


def _lti_exponents(hb: HarmonicBalance, g: np.ndarray) -> np.ndarray:
    r"""The :math:`2|g|` exponents of :math:`(\lambda^2M_g + \lambda C_g + K_g)p = 0`.

    Undamped with symmetric :math:`M_g \succ 0`, :math:`K_g`: :math:`\lambda = \pm
    i\sqrt\theta` from the symmetric-definite problem :math:`K_g\phi = \theta M_g\phi`, so
    the multipliers lie on the unit circle to rounding. Eigenvalues :math:`\theta` within
    the backward error of ``eigh`` of zero (the constant pressure of a closed box,
    :math:`K_g1 = 0`) are zero: a neutral double multiplier at +1. Otherwise the
    companion form.
    """
    ix = np.ix_(g, g)
    m, c, k = (sp.csr_matrix(a)[g][:, g].toarray() if sp.issparse(a)
               else np.asarray(a, dtype=float)[ix] for a in hb.matrices[:3])
    symmetric = (np.abs(m - m.T).max() <= 1e-14 * np.abs(m).max()
                 and np.abs(k - k.T).max() <= 1e-14 * max(np.abs(k).max(), 1e-300))
    if not np.any(c) and symmetric:
        theta = sla.eigh(k, m, eigvals_only=True)
        # eigh is backward stable: |d theta| <= p(n) eps ||M^-1/2 K M^-1/2||
        floor = 10.0 * g.size * np.finfo(float).eps * np.abs(theta).max()
        theta = np.where(np.abs(theta) <= floor, 0.0, theta)
        root = np.sqrt(theta.astype(complex))  # i sqrt(theta) for theta >= 0
        return np.concatenate([1j * root, -1j * root])
    return _companion_eig(k, c, m, m)[0]


def _check_trivial(trivial: np.ndarray, trivial_tol: float) -> None:
    """Warn when the multipliers removed as trivial are not near +1."""
    dev = float(np.abs(trivial - 1.0).max()) if trivial.size else 0.0
    if dev > trivial_tol:
        warnings.warn(
            f"the multipliers removed as trivial are {dev:.2e} from +1 (trivial_tol = "
            f"{trivial_tol:g}): the orbit is not an exact periodic solution of the model "
            "Hill's method ran on, or it is not autonomous", ContbandWarning, stacklevel=3)


def _companion_eig(jac: np.ndarray, d1: np.ndarray, d2: np.ndarray, m: np.ndarray):
    """Eigenpairs of :math:`(\\lambda^2\\Delta_2 + \\lambda\\Delta_1 + J)y = 0` in companion form.

    The pencil :math:`[0\\ I;\\ -J\\ {-\\Delta_1}]z = \\lambda[I\\ 0;\\ 0\\ \\Delta_2]z`,
    :math:`z = (y, \\lambda y)`. :math:`\\Delta_2 = I\\otimes M`; when the mass matrix is
    well conditioned (pivot ratio of its LU above 1e-10) it is inverted block by block and
    the standard eigenproblem is solved (measured about 15 times faster than the QZ
    algorithm at 2N = 1700), otherwise the generalized one. Returns all eigenvalues and
    the full vectors.
    """
    N = jac.shape[0]
    n = m.shape[0]
    lu, piv = sla.lu_factor(m, check_finite=False)
    u = np.abs(np.diag(lu))
    if u.min() > 1e-10 * u.max():  # cheap conditioning test on the pivots
        mi = sla.lu_solve((lu, piv), np.eye(n))
        r = N // n

        def solve(a):
            return (mi @ a.reshape(r, n, N)).reshape(N, N)

        a = np.block([[np.zeros((N, N)), np.eye(N)], [-solve(jac), -solve(d1)]])
        return np.linalg.eig(a)
    a = np.block([[np.zeros((N, N)), np.eye(N)], [-jac, -d1]])
    b = np.block([[np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), d2]])
    return sla.eig(a, b)


def needs_state_model(hb: HarmonicBalance, omega: float) -> bool:
    """True if the system condenses states into harmonic operators (:math:`k \\ge 1`).

    Such operators are linear per-harmonic dynamic stiffnesses that depend on the
    frequency; Hill's method needs the states they eliminated. A static-harmonic
    operator alone (the pressure gauge of the ``full`` band) does not count.
    """
    sysm = hb.system
    return sysm.has_harmonic_operator and any(
        op is not None for op in hb.harmonic_operators_at(omega)[1:])


#: State models already built, per system object and mode count (systems are immutable).
_STATE_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def state_model(system: System, n_modes: int | None = None) -> ModalStateBand:
    """The state model used for the stability of ``system`` (cached per system object).

    Parameters
    ----------
    system
        A :class:`~contband.systems.fluid.band.BandInAir` (any formulation).
    n_modes
        Fluid modes of the state model: ``None`` keeps a ``modal`` band's own modes
        (exact) and gives the others
        :data:`~contband.systems.fluid.modal_state.DEFAULT_STATE_MODES`; ``0`` keeps all.
    """
    if not isinstance(system, BandInAir):
        raise ParameterError(
            f"model '{system.name}' condenses states into harmonic operators but has no "
            "state model for Hill's method")
    per = _STATE_MODELS.setdefault(system, {})
    if n_modes not in per:
        per[n_modes] = ModalStateBand.from_band(system, n_modes)
    return per[n_modes]


def to_state_model(hb: HarmonicBalance, x: np.ndarray, omega: float, *,
                   n_modes: int | None = None) -> tuple[HarmonicBalance, np.ndarray]:
    """Lift an HB solution of a condensed band to its modal state model.

    The string coefficients are kept and the fluid modal coordinates are solved
    harmonic by harmonic from the linear fluid equation
    (:meth:`~contband.systems.fluid.modal_state.ModalStateBand.lift`). For a ``modal``
    band with its own modes the result solves the state model's HB equations exactly.

    Returns
    -------
    hb_state : HarmonicBalance
        The state model discretized with the same harmonics and time samples.
    x_state : numpy.ndarray
        Its coefficients.
    """
    st = state_model(hb.system, n_modes)
    if hb.n_dof != st.n_string:
        raise ParameterError(f"expected {st.n_string} string DOFs, the solution has {hb.n_dof}")
    hb_state = HarmonicBalance(st, hb.n_harmonics, hb.n_time, hb.nonlinearity_degree)
    return hb_state, st.lift(hb.coefficients(x), omega).ravel()


def band_floquet(hb: HarmonicBalance, x: np.ndarray, omega: float, xi: float = 0.0, *,
                 n_modes: int | None = None, autonomous: bool = False,
                 n_trivial: int | None = None, criterion: str = "eigenvector",
                 tol: float = 1e-6, n_harmonics: int | None = None,
                 trivial_tol: float = TRIVIAL_TOL) -> Floquet:
    r"""Floquet multipliers of a condensed band solution by Hill's method on its state model.

    The HB solution ``x`` of a ``decomposed`` or ``modal``
    :class:`~contband.systems.fluid.band.BandInAir` is lifted to the state model
    (string DOFs + fluid modal coordinates, :func:`to_state_model`) and :func:`floquet`
    runs there. Only the string motion :math:`q(t)` enters the variational equation
    (the fluid is linear), so the result is exact for a ``modal`` band with its own
    modes and, for ``decomposed``, converges with ``n_modes`` (the truncated modes act
    through the static correction, an added mass).

    Parameters
    ----------
    hb, x, omega, xi
        The band's discretization and solution.
    n_modes
        Fluid modes of the state model, see :func:`state_model`.
    autonomous, n_trivial, criterion, tol, n_harmonics, trivial_tol
        As for :func:`floquet`.
    """
    hb_s, x_s = to_state_model(hb, x, omega, n_modes=n_modes)
    fl = floquet(hb_s, x_s, omega, xi, autonomous=autonomous, n_trivial=n_trivial,
                 criterion=criterion, tol=tol, n_harmonics=n_harmonics,
                 trivial_tol=trivial_tol)
    st = hb_s.system
    return dataclasses.replace(
        fl, model=f"modal state model: {st.n_string} string DOFs + {st.n_modes} fluid modes")


def _distinct_classes(ranked: np.ndarray, omega: float, count: int) -> tuple[np.ndarray, int]:
    """The first ``count`` exponents of ``ranked`` that are not shifted copies of each other.

    Two Hill eigenvalues that differ by :math:`ik\\omega`, :math:`k \\ne 0`, represent the
    same multiplier; for a negative real multiplier both copies at
    :math:`\\mathrm{Im}\\,\\lambda = \\pm\\omega/2` rank equally and only one may be kept.
    When fewer than ``count`` classes exist (two modes whose exponents differ by exactly
    :math:`ik\\omega` share a multiplier), the best-ranked skipped ones fill the set.
    Returns the exponents and how many were filled in.
    """
    chosen: list[complex] = []
    skipped: list[complex] = []
    for lam in ranked:
        dup = False
        for s in chosen:
            d = lam - s
            k = round(d.imag / omega)
            if k != 0 and abs(d - 1j * k * omega) <= 1e-6 * (abs(s) + omega):
                dup = True
                break
        if dup:
            skipped.append(lam)
        else:
            chosen.append(lam)
            if len(chosen) == count:
                break
    missing = count - len(chosen)
    return np.array(chosen + skipped[:missing]), max(missing, 0)


def _centroids(vec: np.ndarray, h: int, n: int, dofs: np.ndarray | None = None) -> np.ndarray:
    """Mean harmonic index of each eigenvector in the complex basis :math:`e^{ik\\tau}`.

    Over the DOFs ``dofs`` of each harmonic block (default: all ``n``).

    The real cos/sin layout merges harmonics :math:`\\pm k`; rewritten as
    :math:`z_{\\pm k} = (a_k \\mp i b_k)/2` each shifted copy :math:`\\lambda + ik\\omega` of a
    Floquet exponent has its eigenvector centred at :math:`-k`; the physical copy is the
    one centred at 0.
    """
    v = vec.reshape(2 * h + 1, n, -1)
    if dofs is not None:
        v = v[:, dofs]
    a, b = v[1::2], v[2::2]
    pos = np.abs(0.5 * (a - 1j * b)) ** 2  # harmonic +k
    neg = np.abs(0.5 * (a + 1j * b)) ** 2  # harmonic -k
    k = np.arange(1, h + 1)[:, None, None]
    total = np.abs(v[0]) ** 2
    num = (k * (pos - neg)).sum(axis=(0, 1))
    den = total.sum(axis=0) + (pos + neg).sum(axis=(0, 1))
    return num / np.maximum(den, 1e-300)

