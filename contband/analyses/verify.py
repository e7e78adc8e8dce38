r"""Independent verification of harmonic-balance points by time integration.

The accuracy contract (``tol``, default 1e-4: the relative error of frequency, amplitude
and Fourier coefficients, docs/theory.md §5) is checked here without harmonic balance:
each chosen point's model is rebuilt, written in first order and integrated in time by
a stiff implicit integrator with the exact Jacobian
(:mod:`contband.analyses.integration`; scipy's ``Radau`` by default, ``rtol`` =
min(1e-7, 1e-3 tol), ``atol`` = ``rtol`` times the amplitude in each state's units, so
that the integration error, measured at about 0.4 ``rtol``, is 1e-3 of what is checked).
All measures are relative to the oscillation amplitude
:math:`A = \max_{t,j}|q_j(t) - a_{0,j}|` (a static offset, e.g. the buckled equilibrium
of a supercritical string, hides nothing):

* from the HB state :math:`z(0) = (q_{HB}(0), \dot q_{HB}(0))`, the **periodicity defect**
  :math:`\|q(T) - q(0)\|_\infty / A` (the velocity part, :math:`v/|\omega|`, is reported
  as ``defect_velocity``: harmonic :math:`k` enters it :math:`k` times, so it is not
  the contract's measure) and the **distance** from the HB orbit,
  :math:`\max_t\|q(t) - q_{HB}(t)\|_\infty / A`, over ``periods`` periods;
* where the model is small enough (:data:`~contband.analyses.shooting.SHOOT_MAX`
  states), the **error**: the true periodic orbit :math:`q^*` is found by Newton
  shooting from the HB state (:mod:`contband.analyses.shooting`) and
  :math:`\max_t\|q^*(t) - q_{HB}(t)\|_\infty / A` is the HB error itself; the monodromy
  matrix gives the Floquet multipliers as a by-product.

A point **meets the contract** when its error is at most ``tol`` (free vibration: and
the frequency error :math:`|T^* - T|/T`); without an error (a large model, or a fold,
where shooting at fixed frequency is singular), when the defect is at most
:math:`\text{tol}\cdot g_1` and the distance at most :math:`\text{tol}\cdot g_n`,
:math:`g_n = \max(1, |\mu|)^n` the Floquet growth over the :math:`n` integrated periods.
That is evidence within a factor, not the error: a trajectory started :math:`\delta` off
the orbit deviates by :math:`|\Phi(t)\delta|`, in which the velocity error of the
truncated harmonics rings (measured 0.4 to 10 times the error on B1).

Kinds of points:

* **forced**: period :math:`T = 2\pi/|\omega|` of the excitation (or of the subharmonic
  base frequency);
* **free** (backbones, sweeps at fixed amplitude): autonomous. The trajectory's period is
  its first return to :math:`z(0)` and each period is compared with the HB orbit re-timed
  to it; shooting solves for the period and an EPMC damping :math:`\xi` (which makes a
  conservative family regular and converges to zero) at the HB amplitude;
* **EPMC** (a free-vibration point of a damped model, :math:`\xi \ne 0`): the HB solution
  is a periodic orbit only of the model with the artificial term
  :math:`-\xi M_\xi\dot q`; that model is integrated (the physical free motion decays),
  so the check verifies the HB solution of the EPMC problem, not a physical orbit.

Unstable orbits diverge from any state off them: a point with :math:`|\mu| > 1` is
integrated over one period only, and one whose growth in one period would carry a
deviation of ``tol`` beyond :data:`MAX_DEVIATION` of the amplitude is not verifiable in
time (skipped, with the reason). The multipliers come from the shooting, else from the
branch (traced with ``stability=True``; not for EPMC points, whose stored ones are
those of the physical variational equation), else from Hill's method on a small basis.

The condensed fluid of the band is integrated through its modal state model
(:class:`~contband.systems.fluid.modal_state.ModalStateBand`; exact for a ``modal`` band
with its own modes, and with all modes for ``decomposed`` and ``full``), in coordinates
in which its first-order Jacobian is sparse; the measures are taken on the string DOFs.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from contband._core import threads
from contband._core.checks import integer, number
from contband._core.errors import ContbandError, ParameterError
from contband.analyses.harmonic_control import check_tolerance
from contband.analyses.integration import FirstOrder, Orbit
from contband.analyses.shooting import SHOOT_MAX, shoot
from contband.analyses.tracer import DEFAULT_TOL, EPMC_NEGLIGIBLE
from contband.analyses.verification import PointCheck, Verification, select_points
from contband.systems._base import System

#: Periods integrated from the HB state of a point not known to be unstable.
DEFAULT_PERIODS = 3
#: Most periods integrated from one HB state (``periods``, ``--periods``).
MAX_PERIODS = 1000
#: Integrator rtol = min(RTOL_MAX, RTOL_FACTOR * tol): far below the tolerance checked
#: (the measured floor of the defect and distance is about 0.4 rtol, tests/test_verify.py).
RTOL_MAX, RTOL_FACTOR = 1e-7, 1e-3
#: Hill's method is run for the Floquet expectation when n (2H + 1) is at most this.
HILL_MAX = 400
#: A point counts as unstable (one period integrated) when its largest multiplier exceeds
#: 1 + this (a growth of 0.3 % over a few periods does not matter to the check).
UNSTABLE = 1e-3
#: Largest deviation (relative to the amplitude) that a point's expected error, tol times
#: its Floquet growth over one period, may reach: beyond it the deviation is no longer
#: linear in the HB error and the point is not verifiable in time.
MAX_DEVIATION = 0.1
#: Analyses whose points are free vibration (autonomous).
_FREE = {"backbone": True, "response": False, "fold": False}


def _changed(system: System) -> str:
    """``name=value`` of the parameters that differ from their defaults."""
    defaults = {p.name: p.default for p in system.parameters}
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in system.p.items() if defaults.get(k) != v) or "defaults"


# -- rebuilding the model ------------------------------------------------------------------
def _subclasses(cls) -> list[type]:
    out, stack = [], [cls]
    while stack:
        for c in stack.pop().__subclasses__():
            out.append(c)
            stack.append(c)
    return out


def system_from_settings(settings: dict[str, Any]) -> System:
    """The model a branch was computed with, from its stored ``settings["system"]``.

    The class is found by its name among the :class:`System` classes imported (the
    library's models and any user model whose module is imported) and built with the
    stored parameters; a period-``m`` subharmonic branch is wrapped again.

    Raises
    ------
    ParameterError
        One line when the settings have no model or its class is not importable here.
    """
    import contband.systems.coupled_duffing  # noqa: F401 - the library's models
    import contband.systems.duffing  # noqa: F401
    import contband.systems.fluid.band  # noqa: F401
    import contband.systems.string.kirchhoff  # noqa: F401
    import contband.systems.string.vacuum  # noqa: F401
    from contband.systems.subharmonic import Subharmonic

    meta = settings.get("system") or {}
    cname, model = meta.get("class"), meta.get("model")
    if not cname or "parameters" not in meta:
        raise ParameterError("the branch stores no model (settings['system']); pass system=")
    found = [c for c in _subclasses(System) if c.__name__ == cname and c is not Subharmonic
             and getattr(c, "name", None) == model]
    if not found:
        raise ParameterError(f"its model class {cname} (model '{model}') is not importable "
                             "here; import its module or pass system=")
    system = found[0](**meta["parameters"])
    ratio = int(meta.get("subharmonic_ratio") or settings.get("subharmonic_ratio") or 1)
    return Subharmonic(system, ratio) if ratio > 1 else system


def _point_system(base: System, settings: dict, lam: float) -> System:
    """The model at a point: parameter continuations change ``settings["parameter"]``."""
    name = settings.get("parameter")
    if settings.get("analysis") in ("parameter", "fold") and name and math.isfinite(lam):
        return base.with_params(**{name: float(lam)})
    return base


def _integrable(system: System, X: np.ndarray, omega: float):
    """``(model, X_model, structural DOFs, leading, description)`` of what is integrated.

    A band with a condensed (or gauged) fluid becomes its modal state model, integrated
    with its string DOFs leading (:class:`~contband.analyses.integration.FirstOrder`).
    """
    from contband.systems.fluid.band import BandInAir
    from contband.systems.subharmonic import Subharmonic

    inner, ratio = (system.inner, system.ratio) if isinstance(system, Subharmonic) else (
        system, 1)
    if isinstance(inner, BandInAir):
        from contband.analyses.stability import state_model

        modal = inner.formulation == "modal"
        st = state_model(inner, None if modal else 0)
        Xs = st.lift(np.asarray(X)[:, :st.n_string], omega)
        what = (f"modal state model, {st.n_string} string DOFs + {st.n_modes} fluid modes "
                f"({'its own modes' if modal else 'all modes'}: exact)")
        model = Subharmonic(st, ratio) if ratio > 1 else st
        return model, Xs, np.arange(st.n_string), st.n_string, what
    if inner.has_harmonic_operator:
        raise ParameterError(f"model '{system.name}' condenses states into a frequency-"
                             "dependent operator and has no state model to integrate")
    return system, np.asarray(X, dtype=float), np.arange(system.n_dof), None, ""


def _check_integrable(system: System) -> None:
    """Refuse, before any point, a model that cannot be integrated (one line)."""
    from contband.analyses.integration import DENSE_MAX, _is_diagonal
    from contband.systems.fluid.band import BandInAir
    from contband.systems.subharmonic import Subharmonic

    inner = system.inner if isinstance(system, Subharmonic) else system
    if isinstance(inner, BandInAir):
        return
    if inner.has_harmonic_operator:
        raise ParameterError(f"model '{system.name}' condenses states into a frequency-"
                             "dependent operator and has no state model to integrate")
    if 2 * system.n_dof > DENSE_MAX and not _is_diagonal(system.mass()):
        raise ParameterError(
            f"model '{system.name}' has {system.n_dof} DOFs: its first-order form with a "
            f"non-diagonal mass matrix needs a dense Jacobian of {2 * system.n_dof} states "
            f"(at most {DENSE_MAX}); verify a coarser model")


# -- the points of a branch ------------------------------------------------------------------
def _entries(branch) -> list[dict[str, Any]]:
    """``index, label, lam, data, X`` of every point of a Branch or an archived table."""
    rec = getattr(branch, "record", None)
    if rec is not None:  # a BranchTable read from an archive
        return [{"index": i, "label": p["label"], "lam": float(p["lam"]), "data": p["data"],
                 "X": p.get("coefficients")} for i, p in enumerate(rec.points)]
    if not hasattr(branch, "points"):
        raise ParameterError(f"verify needs a Branch or an archived branch table, got "
                             f"{type(branch).__name__}")
    return [{"index": i, "label": p.label, "lam": float(p.lam), "data": p.data,
             "X": p.data.get("_x")} for i, p in enumerate(branch.points)]


def _num(data: dict, key: str, default: float = math.nan) -> float:
    """``data[key]`` as a float; ``default`` where missing (an archive stores NaN there)."""
    v = data.get(key)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


def _is_free(settings: dict, system: System, xi: float) -> bool:
    an = settings.get("analysis", "")
    if an in _FREE:
        return _FREE[an]
    if an == "parameter":
        return settings.get("fixed") in ("amplitude", "free_frequency")
    exc = system.excitation()
    return xi != 0.0 or not any(np.any(e.cos) or np.any(e.sin) for e in exc)


# -- one point ---------------------------------------------------------------------------------
def _floquet(system: System, X: np.ndarray, omega: float, xi: float, free: bool,
             epmc: bool) -> tuple[float, str]:
    """Largest Floquet multiplier magnitude by Hill's method, and ``"Hill"``/``"Hill~"``.

    On a perturbation basis of at most :data:`HILL_MAX` unknowns: the solution truncated
    to fewer harmonics, and the band's state model with
    :data:`~contband.systems.fluid.modal_state.DEFAULT_STATE_MODES` fluid modes, where
    needed (an approximation, marked ``Hill~``; it only sets the expectation).
    """
    from contband.analyses.stability import floquet
    from contband.discretizations.harmonic_balance import HarmonicBalance
    from contband.systems.fluid.band import BandInAir
    from contband.systems.fluid.modal_state import DEFAULT_STATE_MODES
    from contband.systems.subharmonic import Subharmonic

    h = (X.shape[0] - 1) // 2
    n_modes, n = None, system.n_dof
    inner = getattr(system, "inner", system)
    if isinstance(inner, BandInAir):  # Hill runs on its state model
        own = inner.formulation == "modal" and inner.modal_theta.size <= DEFAULT_STATE_MODES
        n_modes = None if own else DEFAULT_STATE_MODES
        n = inner.string.n_dof + (inner.modal_theta.size if own else DEFAULT_STATE_MODES)
        X = X[:, :inner.string.n_dof]
        if inner.formulation == "full":  # the same model, condensed
            cond = inner.with_params(formulation="decomposed")
            system = Subharmonic(cond, system.ratio) if system is not inner else cond
    k_exc = max((e.harmonic for e in system.excitation()), default=1)
    hh = max(1, k_exc, min(h, (HILL_MAX // n - 1) // 2))
    approx = hh < h or n_modes is not None
    with warnings.catch_warnings():
        # only the expectation is needed here: Hill's accuracy warnings (trivial
        # multipliers off +1 on a truncated basis) do not concern the check
        from contband._core.errors import ContbandWarning
        warnings.simplefilter("ignore", ContbandWarning)
        fl = floquet(HarmonicBalance(system, hh), X[:2 * hh + 1].ravel(), omega, xi,
                     autonomous=free, n_trivial=1 if epmc else None, n_modes=n_modes)
    mu = float(np.max(np.abs(fl.multipliers))) if fl.multipliers.size else 1.0
    return mu, "Hill~" if approx else "Hill"


def _return_time(sol, z_ref, guess: float, period: float, sel, wts, t_max: float) -> float:
    """Time near ``guess`` where the integrated state comes closest to ``z_ref``."""
    def f(t):
        d = (sol.sol(t)[sel] - z_ref[sel, None]) * wts[:, None]
        return np.sum(d * d, axis=0)

    lo, hi = guess - 0.2 * period, min(guess + 0.2 * period, t_max)
    ts = np.linspace(lo, hi, 161)
    i = int(np.argmin(f(ts)))
    a, b = ts[max(i - 1, 0)], ts[min(i + 1, ts.size - 1)]
    res = minimize_scalar(lambda t: float(f(np.array([t]))[0]), bounds=(a, b),
                          method="bounded", options={"xatol": 1e-13 * period})
    return float(res.x)


def _tolerances(fo: FirstOrder, orbit: Orbit, scale: np.ndarray, amp: float,
                rtol: float) -> np.ndarray:
    """``atol`` per state: ``rtol`` times the amplitude in that state's units.

    Structural DOFs: the oscillation amplitude times the DOF scale (times
    :math:`|\\omega|` for velocities); auxiliary coordinates of a state model: their
    largest value on the HB orbit.
    """
    n, w = fo.n, abs(orbit.omega)
    out = amp * np.concatenate([scale, w * scale])
    if fo.leading is not None:
        ns = fo.leading
        q, v = orbit.at_phase(np.linspace(0.0, 2 * np.pi, 16 * (2 * orbit.n_harmonics + 1)))
        y = fo.to_state(np.hstack([q, v]))
        for sl in (slice(ns, n), slice(n + ns, 2 * n)):
            out[sl] = np.max(np.abs(y[:, sl])) or out[sl]
    return rtol * np.maximum(out, 1e-12 * amp)


class _Point:
    """One point's model, HB orbit and integrator settings, shared by the measures."""

    def __init__(self, model: System, orbit: Orbit, xi: float, dofs: np.ndarray, leading,
                 free: bool, method: str, rtol: float) -> None:
        self.orbit, self.dofs, self.free, self.method, self.rtol = (orbit, dofs, free,
                                                                     method, rtol)
        self.n, self.w = model.n_dof, abs(orbit.omega)
        self.scale = np.asarray(model.dof_scale(), dtype=float)
        sub = orbit.X[:, dofs] / self.scale[dofs]
        self.amp = Orbit(sub, orbit.omega).oscillation(np.arange(dofs.size))
        if not self.amp > 0:
            return
        self.fo = FirstOrder(model, orbit.omega, xi, leading=leading)
        self.z0 = self.fo.to_state(orbit.state(0.0))  # the structural DOFs are unchanged
        self.atol = _tolerances(self.fo, orbit, self.scale, self.amp, rtol)
        self.sel = np.concatenate([dofs, self.n + dofs])
        self.wts = 1.0 / (self.amp * np.concatenate([self.scale[dofs],
                                                     self.w * self.scale[dofs]]))

    def distance(self, sol, t0: float, t1: float, retime: float | None = None) -> float:
        """:math:`\\max_t\\|q(t) - q_{HB}(t)\\|_\\infty / A` on ``[t0, t1]`` of ``sol``.

        ``retime``: compare with the HB orbit re-timed to the period ``retime`` (free).
        Sampled 32 times per period of the highest harmonic, then the largest sample
        refined on the dense output.
        """
        orbit, dofs, sc = self.orbit, self.dofs, self.scale[self.dofs]
        T = orbit.period

        def dev(t):
            tau = orbit.omega * (t if retime is None else (t - t0) * T / retime)
            q_hb, _ = orbit.at_phase(tau)
            return np.abs((sol.sol(t)[:self.n].T - q_hb)[:, dofs] / sc)

        t = np.linspace(t0, t1, max(128, 32 * (2 * orbit.n_harmonics + 1)) + 1)
        d = dev(t)
        i, j = np.unravel_index(np.argmax(d), d.shape)
        a, b = t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]
        res = minimize_scalar(lambda x: -float(dev(np.array([x]))[0, j]), bounds=(a, b),
                              method="bounded", options={"xatol": 1e-10 * T})
        return max(float(d[i, j]), -float(res.fun)) / self.amp

    def integrate(self, z0, t_end):
        """Integrate from ``z0``; stop if the orbit leaves 10 times its amplitude."""
        dofs, sc, a0 = self.dofs, self.scale[self.dofs], self.orbit.X[0, self.dofs]

        def blow_up(t, z):
            return 10.0 * self.amp - np.max(np.abs((z[dofs] - a0) / sc))
        blow_up.terminal = True
        with threads.solving(self.fo.size, self.fo.sparse):  # Radau's LUs: 2 n states
            return self.fo.integrate(z0, t_end, method=self.method, rtol=self.rtol,
                                     atol=self.atol, events=blow_up)


def _trajectory(pt: _Point, n_periods: int) -> dict[str, Any]:
    """Integrate ``n_periods`` from the HB state: defects, distance, return-time frequency."""
    T, free = pt.orbit.period, pt.free
    t_end = (n_periods + (0.25 if free else 0.0)) * T
    sol = pt.integrate(pt.z0, t_end)
    if sol.status != 0:
        why = "the orbit left 10x its amplitude" if sol.status == 1 else sol.message
        return {"fail": f"integration stopped at t = {sol.t[-1] / T:.3g} T: {why}",
                "steps": sol.t.size}
    ends = [0.0]
    for k in range(1, n_periods + 1):
        if free:
            guess = ends[-1] + (ends[1] if k > 1 else T)
            ends.append(_return_time(sol, pt.z0, guess, T, pt.sel, pt.wts, t_end))
        else:
            ends.append(k * T)
    z1 = sol.y[:, -1] if ends[1] == t_end else sol.sol(ends[1])
    dz = (z1 - pt.z0)[pt.sel] * pt.wts
    nd = pt.dofs.size
    dist = max(pt.distance(sol, ends[k - 1], ends[k], ends[k] - ends[k - 1] if free else None)
               for k in range(1, len(ends)))
    return {"defect": float(np.max(np.abs(dz[:nd]))),
            "defect_velocity": float(np.max(np.abs(dz[nd:]))), "distance": dist,
            "frequency_error": abs(ends[1] - T) / T if free else math.nan,
            "steps": sol.t.size}


def _shooting(pt: _Point, epmc: bool, tol: float, ref: int) -> dict[str, Any]:
    """The true periodic orbit by Newton shooting: the HB error and the multipliers."""
    T = pt.orbit.period
    scale = pt.atol / pt.rtol
    shot = shoot(pt.fo, pt.z0, T, scale, free=pt.free, ref=ref, atol=pt.atol, rtol=pt.rtol,
                 method=pt.method, step_tol=1e-3 * tol)
    mu = np.abs(shot.multipliers)
    if pt.free and mu.size:  # drop the trivial multipliers (phase; energy if conservative)
        k = 1 if epmc else 2
        mu = np.delete(mu, np.argsort(np.abs(shot.multipliers - 1.0))[:k])
    out = {"multiplier": float(mu.max()) if mu.size else 1.0}
    if not shot.converged:
        near = shot.multipliers[np.argsort(np.abs(shot.multipliers - 1.0))]
        fold = not pt.free and near.size and abs(near[0] - 1.0) < 1e-2
        out["note"] = ("a fold: shooting at its frequency is singular (a multiplier at +1)"
                       if fold else f"shooting: {shot.message}")
        return out
    sol = pt.fo.integrate(shot.z, shot.period, method=pt.method, rtol=pt.rtol, atol=pt.atol)
    out["error"] = pt.distance(sol, 0.0, shot.period, shot.period if pt.free else None)
    if pt.free:
        out["frequency_error"] = abs(shot.period - T) / T
    return out


def _check(entry: dict, system: System, settings: dict, *, periods: int, tol: float,
           method: str, rtol: float, info: dict) -> PointCheck:
    """Verify one point (``info`` receives the model description and the Jacobian kind)."""
    d = entry["data"]
    row = PointCheck(entry["index"], entry["label"], _num(d, "F"), _num(d, "amplitude"),
                     int(_num(d, "harmonics", -1)))
    X = entry["X"]
    if X is None or not math.isfinite(_num(d, "omega")):
        row.skipped, row.note = True, "no stored HB state (coefficients and omega)"
        return row
    X = np.asarray(X, dtype=float)
    if row.harmonics < 1:
        row.harmonics = (X.shape[0] - 1) // 2
    omega, xi = _num(d, "omega"), _num(d, "xi", 0.0)
    sysp = _point_system(system, settings, entry["lam"])
    free = _is_free(settings, sysp, xi)
    epmc = free and abs(xi) > EPMC_NEGLIGIBLE * abs(omega)
    xi = xi if free else 0.0
    row.kind = "EPMC" if epmc else ("free" if free else "forced")
    model, Xm, dofs, leading, what = _integrable(sysp, X, omega)
    pt = _Point(model, Orbit(Xm, omega), xi, dofs, leading, free, method, rtol)
    if _num(d, "linear_limit", 0.0) == 1.0 or not pt.amp > 0:
        row.skipped, row.note = True, "zero amplitude (an equilibrium or the linear limit)"
        return row
    info.setdefault("model", what)
    info.setdefault("jacobian", "sparse" if pt.fo.sparse else "dense")
    info.setdefault("states", pt.fo.size)
    shot: dict[str, Any] = {}
    mu = _num(d, "max_multiplier") if not epmc else math.nan
    row.multiplier_source = "stored" if math.isfinite(mu) else ""
    if leading is None and pt.fo.size <= SHOOT_MAX and not tol * mu > MAX_DEVIATION:
        shot = _shooting(pt, epmc, tol, sysp.amplitude_dof())
        mu, row.multiplier_source = shot["multiplier"], "monodromy"
    if not math.isfinite(mu):
        mu, row.multiplier_source = _floquet(sysp, X, omega, xi, free, epmc)
    row.multiplier = mu
    if tol * mu > MAX_DEVIATION:
        row.skipped = True
        row.note = (f"not verifiable in time: unstable, a deviation grows x{mu:.2g} per "
                    f"period (one of tol would exceed {MAX_DEVIATION:g} of the amplitude "
                    "within one period)")
        return row
    unstable = mu > 1.0 + UNSTABLE
    row.periods = 1 if unstable else periods
    m = _trajectory(pt, row.periods)
    row.steps = int(m.get("steps", 0))
    if "fail" in m:
        row.note = m["fail"]
        return row
    g = max(1.0, mu)
    row.defect, row.defect_velocity = m["defect"], m["defect_velocity"]
    row.distance, row.frequency_error = m["distance"], m["frequency_error"]
    row.error = shot.get("error", math.nan)
    row.frequency_error = shot.get("frequency_error", row.frequency_error)
    row.limit = tol * g ** row.periods
    freq_ok = not row.frequency_error > tol
    notes = [shot["note"]] if "note" in shot else []
    if math.isfinite(row.error):  # the HB error itself
        row.ok = bool(row.error <= tol and freq_ok)
    else:  # the trajectory from the HB state only: a bound (docs/theory.md §10)
        row.ok = bool(row.defect <= tol * g and row.distance <= row.limit and freq_ok)
        notes.append("judged on defect and distance")
    if unstable:
        notes.append(f"unstable: one period, a deviation grows x{mu:.3g} per period")
    if epmc:
        notes.append(f"EPMC term integrated, xi = {xi:.3g} (the physical motion decays)")
    row.note = "; ".join(notes)
    return row


def _options(settings: dict, tol, periods, rtol, method) -> tuple[float, int, float]:
    """Checked ``tol``, ``periods`` and ``rtol`` (defaults filled in) and ``method``."""
    from contband.analyses.integration import METHODS

    tol = check_tolerance("tol", settings.get("tol") or DEFAULT_TOL if tol is None else tol)
    periods = DEFAULT_PERIODS if periods is None else integer("periods", periods, 1,
                                                              MAX_PERIODS)
    if rtol is None:  # BDF's error grows over a period ~100 times more (measured)
        rtol = min(RTOL_MAX, RTOL_FACTOR * tol) * (1e-2 if method == "BDF" else 1.0)
    rtol = number("rtol", rtol, positive=True)
    if rtol > 1e-2 * tol:
        raise ParameterError(f"rtol must be well below tol (<= 1e-2 tol = {1e-2 * tol:g}) so "
                             f"that the check measures the HB error, got {rtol:g}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return tol, periods, rtol


@threads.managed
def verify(branch, system: System | None = None, *, points=None, periods: int | None = None,
           tol: float | None = None, method: str = "Radau", rtol: float | None = None,
           progress=None) -> Verification:
    """Check points of a branch against the accuracy contract by time integration.

    Parameters
    ----------
    branch
        A :class:`~contband.continuation.branch.Branch` or a branch read from an archive
        (:func:`contband.load`).
    system
        The model; default: rebuilt from the branch's stored settings
        (:func:`system_from_settings`). Parameter continuations and fold curves set
        the continued parameter to each point's value.
    points
        Which points (:func:`select_points`): default the labelled ones and about
        :data:`DEFAULT_SPREAD` spread along the branch; ``"all"``; indices, ranges, labels.
    periods
        Periods integrated from the HB state (default :data:`DEFAULT_PERIODS`, at most
        1000); one for a point known to be unstable.
    tol
        The contract checked, in :data:`~contband.analyses.harmonic_control.TOL_RANGE`
        (1e-13 to 0.5; default: the branch's ``tol``, else 1e-4).
    method
        ``"Radau"`` (default) or ``"BDF"`` (:func:`scipy.integrate.solve_ivp`).
    rtol
        Integrator tolerance (default ``min(1e-7, 1e-3 tol)``, 100 times smaller for
        ``BDF``, whose error over a period is about that much larger); ``atol`` is ``rtol`` times
        the oscillation amplitude in each state's units (DOF scale, times
        :math:`|\\omega|` for velocities).
    progress
        Called as ``progress(done, total, row)`` after each point.

    Returns
    -------
    Verification
        ``rows`` (one :class:`PointCheck` per point), ``ok``, and ``lines()``: the report.

    Raises
    ------
    ParameterError
        Bad arguments, or a model that cannot be rebuilt or integrated (one line).
    """
    settings = dict(getattr(branch, "settings", None) or {})
    name = str(getattr(branch, "name", "branch"))
    entries = _entries(branch)
    if not entries:
        raise ParameterError(f"branch '{name}' has no points to verify")
    tol, periods, rtol = _options(settings, tol, periods, rtol, method)
    chosen = select_points(points, [e["label"] for e in entries])
    if system is None:
        system = system_from_settings(settings)
    elif not isinstance(system, System):
        raise ParameterError(f"system must be a System, got {type(system).__name__}")
    _check_integrable(system)
    params = _changed(system)
    info: dict[str, Any] = {}
    out = Verification(name, tol, "", info, n_points=len(entries))
    for j, i in enumerate(chosen):
        t0 = time.perf_counter()
        try:
            row = _check(entries[i], system, settings, periods=periods, tol=tol,
                         method=method, rtol=rtol, info=info)
        except (ContbandError, np.linalg.LinAlgError) as exc:
            row = PointCheck(i, entries[i]["label"], note=f"failed: {exc}")
        row.seconds = time.perf_counter() - t0
        out.rows.append(row)
        if progress is not None:
            progress(j + 1, len(chosen), row)
    analysis = settings.get("analysis") or "branch"
    out.model = f"{analysis} of {system.name} ({params})" + (
        f", integrated as its {info['model']}" if info.get("model") else "")
    out.integrator = {"method": method, "rtol": rtol, "jacobian": info.get("jacobian", "-"),
                      "states": info.get("states", 0)}
    return out


__all__ = ["DEFAULT_PERIODS", "PointCheck", "Verification", "select_points",
           "system_from_settings", "verify"]
