"""Checks of what a model's methods promise beyond shapes: exact tangents, valid loads.

:mod:`~contband.discretizations._model` checks every value a model returns (shape,
NaN/inf, exceptions). A tangent of the right shape can still be wrong: a factor off, an
entry missing from :attr:`~contband.systems._base.System.tangent_pattern`, or ``None``
for ``dfdqd`` while the force depends on the velocity. Newton then converges slowly or
not at all, and the run ends as "did not converge" or "stalled" with no hint; worse,
Floquet multipliers, folds and branch points come from the same Jacobian. So the first
time a model's tangent is evaluated at a state of finite, nonzero size,
:func:`check_tangent` compares it with central differences of the force along random
directions of ``q`` and ``dq/dt`` (four force evaluations, once per model class and
options per process) and raises a :class:`~contband._core.errors.ModelError` naming the
method, the DOF, both values and the state.

A model whose tangent is approximate on purpose sets ``check_tangent = False`` on its
class. :func:`excitations` and :func:`linear_derivative` refuse loads and parameter
derivatives of the wrong shape or with NaN/inf.
"""

from __future__ import annotations

import numpy as np

from contband._core.errors import ModelError

#: Relative disagreement between the tangent and central differences that is reported.
#: Central differences at a step of 1e-6 of the state agree with an exact tangent to
#: about 1e-9 on smooth forces; a wrong tangent is off by far more than this.
RTOL = 1e-3
#: The difference step, relative to the size of the state (the directions' scale).
STEP = 1e-6

#: Inconclusive comparisons (a force that vanishes where it is taken) before the check
#: gives up for that model: it must not double the cost of a run where it says nothing.
MAX_ATTEMPTS = 20

_checked: set = set()  # (class, options) whose tangent agreed with the differences
_attempts: dict = {}  # (class, options) -> inconclusive comparisons so far


def _key(system):
    options = tuple(sorted((k, v) for k, v in getattr(system, "p", {}).items()
                           if isinstance(v, (str, bool, int)) and not isinstance(v, float)))
    return type(system), options


def _name(system, method: str) -> str:
    return f"{type(system).__name__}.{method}"


def _apply(values: np.ndarray, rows, cols, v: np.ndarray) -> np.ndarray:
    """The tangent (values on the pattern, per time sample) times ``v``, per sample."""
    out = np.zeros_like(v)
    np.add.at(out, (slice(None), rows), values * v[:, cols])
    return out


def _differences(system, q, qd, dq, dqd, h):
    """Central differences of the force along ``(dq, dqd)``, both sides in one call."""
    n = q.shape[0]
    qs = np.concatenate([q + h * dq, q - h * dq])
    qds = np.concatenate([qd + h * dqd, qd - h * dqd])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        f = np.asarray(system.nonlinear_force(qs, qds), dtype=float)
    if f.shape != qs.shape:
        return None, 0.0
    return (f[:n] - f[n:]) / (2.0 * h), float(np.max(np.abs(f), initial=0.0))


AGREES, UNKNOWN = "agrees", "inconclusive"


def _disagreement(system, q, qd, dq, dqd, jv):
    """``(relative error, DOF, tangent value, difference value)``, or a word.

    :data:`AGREES`, or :data:`UNKNOWN` where the comparison says nothing: both sides
    within rounding noise of zero (a force that vanishes here, e.g. at a parameter
    value of 0) or a non-finite difference. A disagreement must hold at two steps (a
    tenfold smaller one too): a truncation error of a strongly curved force drops a
    hundredfold, a wrong tangent does not.
    """
    found: tuple | str = AGREES
    for h in (STEP, 0.1 * STEP):  # the directions carry the size of the state
        fd, fmax = _differences(system, q, qd, dq, dqd, h)
        if fd is None or not (np.all(np.isfinite(fd)) and np.all(np.isfinite(jv))):
            return UNKNOWN
        noise = 1e3 * np.finfo(float).eps * fmax / h  # rounding error of the differences
        err = np.abs(jv - fd)
        scale = max(float(np.max(np.abs(fd))), float(np.max(np.abs(jv))))
        worst = float(np.max(err))
        if scale <= noise or scale == 0.0:
            return UNKNOWN
        if worst <= RTOL * scale or worst <= noise:
            return AGREES
        t, dof = np.unravel_index(int(np.argmax(err)), err.shape)
        found = (worst / scale, int(dof), float(jv[t, dof]), float(fd[t, dof]))
    return found


def check_tangent(system, q: np.ndarray, qd: np.ndarray, dfdq: np.ndarray,
                  dfdqd: np.ndarray | None) -> None:
    """Compare the tangent at ``(q, qd)`` with central differences of the force.

    Parameters
    ----------
    system
        The model; skipped when its class sets ``check_tangent = False`` or the model
        (class and options) already passed.
    q, qd
        ``(n_time, n_dof)`` displacements and velocities where the tangent was taken.
    dfdq, dfdqd
        The tangent's values on ``tangent_pattern``, ``(n_time, nnz)``; ``dfdqd`` may
        be None (no velocity dependence claimed).

    Raises
    ------
    ModelError
        The tangent disagrees with the differences by more than :data:`RTOL`: the
        message names the method, the part (``dfdq`` or ``dfdqd``), the DOF and both
        values.
    """
    if not getattr(system, "check_tangent", True):
        return
    key = _key(system)
    if key in _checked or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        return
    if not np.any(q):  # the linear start (q = 0): a tangent of zero size says nothing
        return
    if _attempts.get(key, 0) >= MAX_ATTEMPTS:
        return
    rows, cols = (np.asarray(v) for v in system.tangent_pattern)
    rng = np.random.default_rng(12345)
    # directions of the size of each DOF's motion (the whole state's where it is at rest)
    verdicts = []
    for part, base in (("dfdq", q), ("dfdqd", qd)):
        size = np.max(np.abs(base), axis=0)
        size = np.where(size > 0, size, max(float(np.max(size)), float(np.max(np.abs(q)))))
        v = rng.standard_normal(q.shape) * size
        zero = np.zeros_like(v)
        values = dfdq if part == "dfdq" else dfdqd
        jv = zero if values is None else _apply(values, rows, cols, v)
        dq, dqd = (v, zero) if part == "dfdq" else (zero, v)
        bad = _disagreement(system, q, qd, dq, dqd, jv)
        verdicts.append(bad)
        if isinstance(bad, str):
            continue
        rel, dof, got, want = bad
        force, tangent = _name(system, "nonlinear_force"), _name(system, "nonlinear_tangent")
        if values is None:
            raise ModelError(
                f"{tangent} returned None for dfdqd (no velocity dependence), but "
                f"{force} changes with dq/dt: at DOF {dof} its derivative along a random "
                f"velocity direction is {want:.6g} (max |q| = {float(np.max(np.abs(q))):.6g},"
                f" max |dq/dt| = {float(np.max(np.abs(qd))):.6g}); return dfdqd on "
                "tangent_pattern")
        raise ModelError(
            f"{tangent} ({part}) does not match central differences of {force}: at DOF "
            f"{dof} the derivative along a random direction is {got:.6g} by the tangent and "
            f"{want:.6g} by differences (relative error {rel:.2g}, max |q| = "
            f"{float(np.max(np.abs(q))):.6g}); check the tangent's values and "
            "tangent_pattern (entries outside the pattern are dropped), or set "
            "check_tangent = False on a model whose tangent is approximate on purpose")
    # passed once the displacement part was conclusive (the velocity part vanishes for
    # every model without velocity dependence: it agrees or says nothing)
    if verdicts[0] == AGREES:
        _checked.add(key)
    else:
        _attempts[key] = _attempts.get(key, 0) + 1


def excitations(system, loads, what: str = "excitation()") -> None:
    """Refuse loads that are not :class:`Excitation` s of ``n_dof`` finite entries."""
    n = system.n_dof
    where = _name(system, what)
    try:
        loads = tuple(loads)
    except TypeError:
        raise ModelError(f"{where} returned {type(loads).__name__}, not a tuple of "
                         "Excitation") from None
    for i, e in enumerate(loads):
        harmonic = getattr(e, "harmonic", None)
        if not hasattr(e, "cos") or not isinstance(harmonic, (int, np.integer)) \
                or isinstance(harmonic, bool) or harmonic < 0:
            raise ModelError(f"{where}[{i}] is {type(e).__name__}, not an Excitation "
                             "(harmonic >= 0, cos, sin)")
        for side in ("cos", "sin"):
            a = np.asarray(getattr(e, side), dtype=float)
            if a.shape != (n,):
                raise ModelError(f"{where}[{i}].{side} has shape {a.shape}; expected "
                                 f"({n},) (n_dof = {n})")
            if not np.all(np.isfinite(a)):
                raise ModelError(f"{where}[{i}].{side} has NaN or inf entries")


def linear_derivative(system, name: str, der) -> None:
    """Refuse a :class:`LinearDerivative` of the wrong shapes or with NaN/inf."""
    n = system.n_dof
    where = _name(system, f"linear_derivative({name!r})")
    for part in ("dM", "dC", "dK", "dMxi"):
        a = getattr(der, part, None)
        if a is None:
            continue
        if getattr(a, "shape", None) != (n, n):
            raise ModelError(f"{where}.{part} has shape {getattr(a, 'shape', None)}; "
                             f"expected ({n}, {n}) (n_dof = {n})")
        data = a.data if hasattr(a, "nnz") else np.asarray(a, dtype=float)
        if not np.all(np.isfinite(data)):
            raise ModelError(f"{where}.{part} has NaN or inf entries")
    excitations(system, der.dexcitation, f"linear_derivative({name!r}).dexcitation")
