"""How a branch starts: the first unknowns (and, where needed, the first point).

* :func:`linear_start`: a linear mode, the start of a backbone at ``A -> 0``;
* :func:`linear_guess` (with :func:`response_scale`, the weights of its arclength norm):
  the linearised forced response, the start of a frequency sweep;
* :func:`linear_crossing` and :func:`linear_limit`: the linear limit of a free vibration
  at a fixed frequency, where the linear frequency passes it as a parameter varies;
* :func:`fold_start`: a fold of a forced response, the start of a fold curve;
* :func:`rotating_wave_seed`: an HB solution at finite amplitude from the rotating-wave
  estimate of a string above the critical speed
  (:mod:`contband.systems.string.rotating_wave`).

A start continued as a branch of its own (a backbone up to an amplitude, a homotopy in
the force or the air density) is in :mod:`contband.analyses.branches` and
:mod:`contband.analyses.homotopy`.
"""

from __future__ import annotations

import logging
import math
import re
import warnings

import numpy as np

from contband._core.checks import show
from contband._core.errors import (
    ContbandError,
    NoSolutionError,
    ParameterError,
    SingularJacobianError,
)
from contband._core.linalg import Factorization
from contband.analyses.problems import Backbone, ForcedResponse
from contband.analyses.tracer import HarmonicControl, make_continuer, trace
from contband.continuation.branch import Branch, Point
from contband.continuation.options import StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System

log = logging.getLogger("contband")

#: Parameter values scanned for the linear limit of a fixed-frequency free vibration.
LINEAR_SCAN = 16
#: Harmonics of the Newton solve from the rotating-wave estimate (before padding to H).
SEED_HARMONICS = 8


def linear_start(system: System, mode: int, n_harmonics: int, ref: int,
                 ref_given: bool = False):
    """Unknowns ``[psi, omega, xi]`` of the linear mode ``mode`` (1-based), with psi_ref = 1."""
    omega, phi = system.linear_mode(mode)
    if abs(phi[ref]) < 1e-8 * np.max(np.abs(phi)):
        if ref_given:
            raise ParameterError(f"mode {mode} has a node at ref_dof = {ref}; choose another "
                                 "mode or ref_dof")
        raise ParameterError(
            f"mode {mode} of model '{system.name}' has a node where the amplitude is "
            "measured (the mid-span deflection for the string models); choose another mode")
    phi = phi / phi[ref]
    psi = np.zeros((2 * n_harmonics + 1, system.n_dof))
    psi[1], psi[2] = phi.real, -phi.imag  # q = Re(phi e^{i tau}) = Re phi cos - Im phi sin
    psi[2, ref] = 0.0
    return np.concatenate([psi.ravel(), [omega, 0.0]]), omega


def linear_guess(hb: HarmonicBalance, omega: float) -> np.ndarray:
    """Solution of the linearised HB equations at ``omega`` (start guess)."""
    ev = hb.evaluate(np.zeros(hb.size), omega, jacobian=True)
    try:
        lu = Factorization(ev.jac_x, hb.factor_blocks(), pencils=hb.factor_pencils())
        return lu.solve(-ev.residual)
    except SingularJacobianError:  # e.g. no static stiffness: least-squares guess
        jac = ev.jac_x.toarray() if hasattr(ev.jac_x, "toarray") else ev.jac_x
        return np.linalg.lstsq(jac, -ev.residual, rcond=None)[0]


def response_scale(hb: HarmonicBalance, w0: float, w1: float, n: int = 17) -> float:
    """Typical size of the response over the range (weights of the arclength norm).

    The linearised first-harmonic response (harmonic operators included) is sampled
    over the range; the largest amplitude, capped at 100 times the median, is returned.
    """
    sizes = []
    hb1 = hb if hb.n_harmonics == 1 else hb.resize(1)
    x = np.zeros(hb1.size)
    # in the units of the arclength weights: DOFs of other kinds (pressures) divided by
    # their scale, so that they do not set the size of the displacements
    scale = np.tile(np.asarray(hb.system.dof_scale(), dtype=float), 3)
    for w in np.linspace(w0, w1, n):
        try:
            ev = hb1.evaluate(x, w, jacobian=True)
            lu = Factorization(ev.jac_x, hb1.factor_blocks(), pencils=hb1.factor_pencils())
            sizes.append(np.max(np.abs(lu.solve(-ev.residual)) / scale))
        except SingularJacobianError:
            continue
    sizes = np.array([s for s in sizes if np.isfinite(s)])
    if sizes.size == 0 or sizes.max() == 0:
        return 1.0
    return float(min(sizes.max(), 100.0 * np.median(sizes)))


def linear_crossing(free: System, name: str, p0: float, p1: float, omega: float,
                    mode: int):
    """First interval from ``p0`` where the linear ``|omega|`` of ``mode`` passes ``omega``.

    Returns ``(interpolated value, scanned value nearest to it)`` or None. Speeds where the
    linear mode does not exist (an error of the model) are skipped.
    """
    prev = None
    for p in np.linspace(p0, p1, LINEAR_SCAN + 1):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a search; the start is solved exactly
                w = abs(free.with_params(**{name: float(p)}).linear_mode(mode)[0])
        except (ContbandError, np.linalg.LinAlgError):
            prev = None
            continue
        if prev is not None and (prev[1] - omega) * (w - omega) <= 0.0 and w != prev[1]:
            t = (omega - prev[1]) / (w - prev[1])
            return prev[0] + t * (p - prev[0]), (prev[0] if t < 0.5 else float(p))
        prev = (float(p), w)
    return None


def linear_limit(problem, u0: np.ndarray, name: str, p_guess: float, target: float,
                 continuer, step, newton) -> Point:
    """The first point of a free vibration at fixed frequency at its linear limit ``a = 0``.

    ``u0`` is a linear mode in the unknowns ``[psi, a, xi]`` of ``problem``
    (:class:`~contband.analyses.problems.FreeFrequency`) with ``a = 0``; Newton on
    ``(psi, xi, p)`` from ``p_guess`` (the constraint row fixes ``a``, the parameter is
    free), and the tangent there.
    """
    cont = make_continuer(continuer, step, newton, [])
    # a = u[hb.size] held at 0, the parameter solved for; oriented towards growing a
    start = cont.start(problem, u0, p_guess, direction=1.0, fix=problem.hb.size)
    if start is None:
        raise NoSolutionError(
            f"the linear limit at F = {target:.6g} near {name} = {p_guess:.6g} did not converge "
            "(or is singular there)")
    log.info("linear limit of F = %.6g at %s = %.8g", target, name, start.lam)
    return start


def backbone_problem(system: System, phi: np.ndarray, omega: float, n_harmonics: int):
    """Backbone problem and unknowns ``[psi, omega, xi]`` from a complex shape (psi_r = 1)."""
    ref = system.amplitude_dof()
    free = system.with_params(force=0.0) if "force" in system.p else system
    hb = HarmonicBalance(free, n_harmonics)
    phi = np.asarray(phi, dtype=complex) / phi[ref]
    psi = np.zeros((2 * n_harmonics + 1, system.n_dof))
    psi[1], psi[2] = phi.real, -phi.imag
    psi[2, ref] = 0.0
    return Backbone(hb, ref, omega), np.concatenate([psi.ravel(), [omega, 0.0]])


def rotating_wave_seed(system: System, amplitude: float, est: dict, h: int) -> Branch:
    """One converged backbone point at ``amplitude`` (A/L) from a rotating-wave estimate.

    ``est`` is :func:`~contband.systems.string.rotating_wave.rotating_wave_estimate`.
    Newton from the one-harmonic estimate with a moderate count first
    (``min(h, SEED_HARMONICS)``); the requested count is then reached by zero padding
    (exact) and re-convergence in the tracer.
    """
    h_seed = min(h, SEED_HARMONICS)
    problem, u0 = backbone_problem(system, est["phi"], est["omega"], h_seed)
    lam0 = math.log(amplitude * system.amplitude_scale())
    seed = trace(problem, u0, lam0, control=HarmonicControl.fixed(h_seed),
                 step=StepOptions(max_points=1), name="rotating_wave_start", events=[])
    if not seed.points:
        raise NoSolutionError(
            f"Newton did not converge from the rotating-wave estimate at A/L = {amplitude:g} "
            f"(F = {est['F']:.4g}, velocity = {system.p['velocity']:g})")
    pt = seed.points[0]
    seed.points = [Point(pt.u, pt.lam, pt.tangent, label="", data=pt.data)]
    return seed


def _pick(branch: Branch, at) -> Point:
    """The point of ``branch`` given by a label such as ``"LP2"`` or by its index."""
    if isinstance(at, (bool, np.bool_)):
        raise ParameterError(f"at must be a label such as 'LP1' or an index, got {at!r}")
    if isinstance(at, (int, np.integer)):
        if not -len(branch) <= at < len(branch):
            raise ParameterError(f"index {at} is outside branch '{branch.name}' "
                                 f"(0 <= index < {len(branch)})")
        return branch.points[int(at)]
    m = re.fullmatch(r"([A-Za-z]+)(\d*)", str(at))
    if m is None or (m.group(2) and int(m.group(2)) < 1):
        raise ParameterError(f"at must be a label with a number >= 1 such as 'LP1', or an "
                             f"index, got {show(at)}")
    label, number = m.group(1).upper(), int(m.group(2) or 1)
    found = branch.special(label)
    if len(found) < number:
        have = sorted({p.label for _, p in branch.special()})
        raise ParameterError(
            f"branch '{branch.name}' has no point {label}{number}: it has {len(found)} point(s) "
            f"labelled {label!r}; labels on the branch: {', '.join(have) or '(none)'}")
    return found[number - 1][1]


def fold_start(start, at, system: System | None):
    """``(hb, point, x_ref, omega_ref)`` of the starting fold of a fold continuation.

    ``start`` is a branch of a forced response traced in this session (``at``: a label
    such as ``"LP2"`` or an index) or a fold :class:`Point` of one with its ``system``.
    """
    if isinstance(start, Point):
        if system is None:
            raise ParameterError("system= is needed to start a fold continuation from a Point")
        n_rows = start.u.size // system.n_dof
        hb = HarmonicBalance(system, (n_rows - 1) // 2)
        if hb.size != start.u.size:
            raise ParameterError(f"the point has {start.u.size} unknowns, which is no harmonic "
                                 f"count for model '{system.name}' ({system.n_dof} DOFs)")
        return hb, start, float(np.max(np.abs(start.u))) or 1.0, abs(start.lam)
    if not isinstance(start, Branch):
        raise ParameterError(f"start must be a Branch of forced_response or a Point, got "
                             f"{type(start).__name__}")
    point = _pick(start, at)
    holder = start.context.get("holder")
    if holder is None:
        raise ParameterError(f"branch '{start.name}' has no run-time context (was it loaded "
                             "from a file?); pass its fold Point and system= instead")
    problem = holder["by_size"].get(point.u.size)
    if not isinstance(problem, ForcedResponse):
        raise ParameterError(
            f"fold continuation starts from a forced response (contband.forced_response); "
            f"branch '{start.name}' is a {type(problem).__name__} branch")
    return problem.hb, point, problem.x_ref, problem.omega_ref
