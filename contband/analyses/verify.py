r"""Independent verification of harmonic-balance points by time integration.

The accuracy contract (``tol``, default 1e-4: the relative error of frequency, amplitude
and Fourier coefficients, docs/theory.md §5) is checked here without harmonic balance:
each chosen point's model is rebuilt, integrated in time from the HB state
:math:`z(0) = (q_{HB}(0), \dot q_{HB}(0))` with a stiff implicit integrator and the exact
Jacobian (:mod:`contband.analyses.integration`), and two numbers are reported, both
relative to the oscillation amplitude :math:`A = \max_{t,j}|q_j(t) - a_{0,j}|` (so that a
static offset, e.g. the buckled equilibrium of a supercritical string, hides nothing):

* the **periodicity defect** :math:`\|z(T) - z(0)\|_\infty / A` after one period
  (velocities divided by :math:`|\omega|`): zero for an exact periodic orbit;
* the **distance** from the HB orbit, :math:`\max_t\|q(t) - q_{HB}(t)\|_\infty / A` over all
  integrated periods.

If the HB state is :math:`\delta` off the true orbit, the defect is about
:math:`|(\Phi - I)\delta|` and the distance after :math:`n` periods at most
:math:`(1 + |\mu|^n)|\delta|` (monodromy :math:`\Phi`, largest Floquet multiplier
:math:`\mu`). A point **meets the contract** when the defect is at most
:math:`\text{tol}\cdot g_1` and the distance at most :math:`\text{tol}\cdot g_n`, with
:math:`g_n = \max(1, |\mu|)^n` the Floquet growth over the integrated span (1 for
stable orbits), and, for free vibration, the measured frequency error at most ``tol``.

Kinds of points:

* **forced**: period :math:`T = 2\pi/|\omega|` of the excitation (or of the subharmonic
  base frequency);
* **free** (backbones, sweeps at fixed amplitude): autonomous, the phase is free. The
  period :math:`T^*` of the integrated orbit is its first return to :math:`z(0)` (the
  minimum of :math:`\|z(t) - z(0)\|` near :math:`T`), the defect is taken there, the
  frequency error is :math:`|T^* - T|/T` and the distance compares each period with
  the HB orbit re-timed to its return time;
* **EPMC** (a free-vibration point of a damped model, :math:`\xi \ne 0`): the HB solution
  is a periodic orbit only of the model with the artificial term
  :math:`-\xi M_\xi\dot q`; that model is integrated (the physical free motion decays),
  so the check verifies the HB solution of the EPMC problem, not a physical orbit.

Unstable orbits diverge from any state off them: a point known to be unstable
(:math:`|\mu| > 1`) is integrated over one period only. The multipliers come from the
branch (traced with ``stability=True``; not used for EPMC points, whose stored ones are
those of the physical variational equation), else from Hill's method where it is cheap,
else they are estimated from the integration itself: the ratio of successive one-period
defects is a power iteration on :math:`\Phi` ("observed").

The condensed fluid of the band is integrated through its modal state model
(:class:`~contband.systems.fluid.modal_state.ModalStateBand`; exact for a ``modal`` band
with its own modes, and with all modes for ``decomposed`` and ``full``); the defect and
distance are measured on the string DOFs.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from contband._core import threads
from contband._core.checks import integer, number
from contband._core.errors import ContbandError, ParameterError
from contband.analyses.integration import FirstOrder, Orbit
from contband.analyses.tracer import DEFAULT_TOL, EPMC_NEGLIGIBLE
from contband.systems._base import System

#: Periods integrated from the HB state of a point not known to be unstable.
DEFAULT_PERIODS = 3
#: Integrator rtol = min(RTOL_MAX, RTOL_FACTOR * tol): far below the tolerance checked
#: (the measured floor of the defect and distance is about 0.4 rtol, tests/test_verify.py).
RTOL_MAX, RTOL_FACTOR = 1e-8, 1e-4
#: Hill's method is run for the Floquet expectation when n (2H + 1) is at most this.
HILL_MAX = 400
#: A point counts as unstable (one period integrated) when its largest multiplier exceeds
#: 1 + this (a growth of 0.3 % over a few periods does not matter to the check).
UNSTABLE = 1e-3
#: Points checked by default: the labelled ones and about this many spread along the branch.
DEFAULT_SPREAD = 8
#: Analyses whose points are free vibration (autonomous).
_FREE = {"backbone": True, "response": False, "fold": False}


# -- results ------------------------------------------------------------------------------
@dataclass
class PointCheck:
    """The verification of one point (see the module docstring for the measures)."""

    index: int
    label: str = ""
    F: float = math.nan
    amplitude: float = math.nan
    harmonics: int = -1
    kind: str = ""
    periods: int = 0
    multiplier: float = math.nan
    multiplier_source: str = ""
    defect: float = math.nan
    defect_velocity: float = math.nan
    distance: float = math.nan
    frequency_error: float = math.nan
    limit: float = math.nan
    ok: bool = False
    skipped: bool = False
    note: str = ""
    seconds: float = 0.0
    steps: int = 0


@dataclass
class Verification:
    """The result of :func:`verify` for one branch."""

    branch: str
    tol: float
    model: str
    integrator: dict[str, Any]
    rows: list[PointCheck] = field(default_factory=list)
    n_points: int = 0

    @property
    def checked(self) -> list[PointCheck]:
        """Rows of the points that were integrated (not skipped)."""
        return [r for r in self.rows if not r.skipped]

    @property
    def ok(self) -> bool:
        """True when at least one point was checked and every checked point meets the contract."""
        return bool(self.checked) and all(r.ok for r in self.checked)

    def lines(self) -> list[str]:
        """The report: header, one row per point, a summary line."""
        it = self.integrator
        out = [f"branch '{self.branch}': {self.model}; {len(self.rows)} of {self.n_points} "
               f"points",
               f"  time integration: {it['method']}, rtol {it['rtol']:.0e}, atol "
               f"{it['rtol']:.0e} x amplitude per state, exact {it['jacobian']} Jacobian "
               f"({it['states']} states); tol {self.tol:.0e}"]
        out.append(f"  {'point':>5} {'label':5} {'F':>10} {'amplitude':>10} {'H':>3} "
                   f"{'kind':6} {'T':>2} {'|mu|':>12} {'defect':>8} {'distance':>8} "
                   f"{'dfreq':>8} {'limit':>8}  ok")
        for r in self.rows:
            mu = (f"{r.multiplier:.4g} {r.multiplier_source}" if math.isfinite(r.multiplier)
                  else "-")
            if r.skipped:
                vals = f"{'':6} {'':>2} {'':>12} {'':>8} {'':>8} {'':>8} {'':>8}  skipped"
            else:
                vals = (f"{r.kind:6} {r.periods:2d} {mu:>12} {_e(r.defect)} {_e(r.distance)} "
                        f"{_e(r.frequency_error)} {_e(r.limit)}  {'yes' if r.ok else 'NO'}")
            out.append(f"  {r.index:5d} {r.label or '-':5} {r.F:10.6g} {r.amplitude:10.4g} "
                       f"{r.harmonics:3d} {vals}" + (f"  ({r.note})" if r.note else ""))
        bad = [r for r in self.checked if not r.ok]
        n = len(self.checked)
        if not n:
            out.append("  nothing verified: no selected point could be integrated")
        elif bad:
            out.append(f"  {len(bad)} of {n} checked points miss the contract (tol "
                       f"{self.tol:g}): {', '.join(str(r.index) for r in bad)}")
        else:
            out.append(f"  all {n} checked points meet the contract: defect and distance "
                       f"<= tol {self.tol:g} x Floquet growth")
        skipped = len(self.rows) - n
        if skipped:
            out[-1] += f"; {skipped} skipped (see their notes)"
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


def _changed(system: System) -> str:
    """``name=value`` of the parameters that differ from their defaults."""
    defaults = {p.name: p.default for p in system.parameters}
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in system.p.items() if defaults.get(k) != v) or "defaults"


def _e(x: float) -> str:
    return f"{x:8.1e}" if math.isfinite(x) else f"{'-':>8}"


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


def select_points(spec, entries: list[dict]) -> list[int]:
    """Indices chosen by ``spec``.

    ``None`` or ``"auto"``: the labelled points and about :data:`DEFAULT_SPREAD` spread
    evenly (first and last included); ``"all"``; ``"special"`` (labelled points); or a
    comma-separated list (or a sequence) of indices (negative from the end), ranges
    ``I:J`` (inclusive) and labels (``LP``: every fold, ``LP2``: the second).
    """
    n = len(entries)
    labels = [e["label"] for e in entries]
    if spec is None or spec == "auto":
        spread = np.unique(np.linspace(0, n - 1, min(n, DEFAULT_SPREAD)).round().astype(int))
        return sorted(set(spread.tolist()) | {i for i, lb in enumerate(labels) if lb})
    if spec == "all":
        return list(range(n))
    if spec == "special":
        return [i for i, lb in enumerate(labels) if lb]
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    out: set[int] = set()
    rule = ("points must be 'auto', 'all', 'special' or a comma-separated list of indices "
            f"(0..{n - 1}, negative from the end), ranges I:J and labels (LP, LP2, ...)")
    for item in items:
        text = str(item).strip()
        try:
            if ":" in text:
                a, b = (_index(int(v), n) for v in text.split(":"))
                if b < a:
                    raise ValueError
                out.update(range(a, b + 1))
            elif text.lstrip("-").isdigit():
                out.add(_index(int(text), n))
            else:
                out.update(_by_label(text, labels))
        except ParameterError:
            raise
        except ValueError:
            raise ParameterError(f"{rule}; got {text!r}") from None
    return sorted(out)


def _index(i: int, n: int) -> int:
    j = i + n if i < 0 else i
    if not 0 <= j < n:
        raise ValueError
    return j


def _by_label(text: str, labels: list[str]) -> list[int]:
    base = text.rstrip("0123456789")
    idx = [i for i, lb in enumerate(labels) if lb == base]
    if base and not idx and base.isalpha() and base.isupper():
        have = sorted({lb for lb in labels if lb})
        raise ParameterError(f"points: the branch has no point labelled {base!r} (its "
                             f"labels: {', '.join(have) or 'none'})")
    if not base or not idx:
        raise ValueError
    if base == text:
        return idx
    k = int(text[len(base):])
    if not 1 <= k <= len(idx):
        raise ValueError
    return [idx[k - 1]]


def _is_free(settings: dict, system: System, xi: float) -> bool:
    an = settings.get("analysis", "")
    if an in _FREE:
        return _FREE[an]
    if an == "parameter":
        return settings.get("fixed") in ("amplitude", "free_frequency")
    exc = system.excitation()
    return xi != 0.0 or not any(np.any(e.cos) or np.any(e.sin) for e in exc)


# -- one point ---------------------------------------------------------------------------------
def _floquet(entry: dict, system: System, X: np.ndarray, omega: float, xi: float,
             free: bool, epmc: bool) -> tuple[float, str]:
    """Largest Floquet multiplier magnitude and where it comes from.

    The branch's own multipliers when it was traced with ``stability=True`` (not for EPMC
    points: those are of the physical variational equation); else Hill's method, on a
    perturbation basis of at most :data:`HILL_MAX` unknowns (the solution truncated to
    fewer harmonics, and the band's state model with
    :data:`~contband.systems.fluid.modal_state.DEFAULT_STATE_MODES` fluid modes, where
    needed: an approximation, marked ``Hill~``; it only sets the expectation).
    """
    from contband.analyses.stability import floquet
    from contband.discretizations.harmonic_balance import HarmonicBalance
    from contband.systems.fluid.band import BandInAir
    from contband.systems.fluid.modal_state import DEFAULT_STATE_MODES

    mu = entry["data"].get("max_multiplier")
    if mu is not None and math.isfinite(mu) and not epmc:
        return float(mu), "stored"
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


def _measure(model: System, orbit: Orbit, xi: float, dofs: np.ndarray, leading,
             free: bool, n_periods: int, method: str, rtol: float) -> dict[str, Any]:
    """Integrate ``n_periods`` from the HB state; the defects, distance, frequency error."""
    n = model.n_dof
    T, w = orbit.period, abs(orbit.omega)
    scale = np.asarray(model.dof_scale(), dtype=float)
    sub = orbit.X[:, dofs] / scale[dofs]
    amp = Orbit(sub, orbit.omega).oscillation(np.arange(dofs.size))
    if not amp > 0:
        return {"skip": "zero amplitude (an equilibrium or the linear limit)"}
    fo = FirstOrder(model, orbit.omega, xi, leading=leading)
    z0 = fo.to_state(orbit.state(0.0))  # the structural DOFs are unchanged
    atol = _tolerances(fo, orbit, scale, amp, rtol)
    t_end = (n_periods + (0.25 if free else 0.0)) * T

    def blow_up(t, z):  # far from the orbit: no point integrating on
        return 10.0 * amp - np.max(np.abs(z[dofs] / scale[dofs] - orbit.X[0, dofs] / scale[dofs]))
    blow_up.terminal = True
    with threads.solving(fo.size, fo.sparse):  # Radau's LUs are of size 2 n
        sol = fo.integrate(z0, t_end, method=method, rtol=rtol, atol=atol, events=blow_up)
    if sol.status != 0:
        why = "the orbit left 10x its amplitude" if sol.status == 1 else sol.message
        return {"fail": f"integration stopped at t = {sol.t[-1] / T:.3g} T: {why}",
                "steps": sol.t.size, "jacobian": "sparse" if fo.sparse else "dense",
                "states": fo.size}
    sel = np.concatenate([dofs, n + dofs])
    wts = 1.0 / (amp * np.concatenate([scale[dofs], w * scale[dofs]]))
    ends = [0.0]
    for k in range(1, n_periods + 1):
        if free:
            guess = ends[-1] + (ends[1] if k > 1 else T)
            ends.append(_return_time(sol, z0, guess, T, sel, wts, t_end))
        else:
            ends.append(k * T)
    zs = [z0] + [sol.y[:, -1] if t == t_end else sol.sol(t) for t in ends[1:]]
    dz = (zs[1] - zs[0])[sel] * wts
    defect_q = float(np.max(np.abs(dz[:dofs.size])))
    defect_v = float(np.max(np.abs(dz[dofs.size:])))
    m = max(64, 16 * (2 * orbit.n_harmonics + 1))
    dist = 0.0
    for k in range(1, len(ends)):
        t = np.linspace(ends[k - 1], ends[k], m + 1)
        # forced: the HB phase omega t; free: the HB orbit re-timed to this return time
        tau = orbit.omega * (t if not free else (t - ends[k - 1]) * T / (ends[k] - ends[k - 1]))
        q_hb, _ = orbit.at_phase(tau)
        q = sol.sol(t)[:n].T
        dist = max(dist, float(np.max(np.abs((q - q_hb)[:, dofs] / scale[dofs])) / amp))
    return {"defect": defect_q, "defect_velocity": defect_v, "distance": dist,
            "frequency_error": abs(ends[1] - T) / T if free else math.nan,
            "steps": sol.t.size, "jacobian": "sparse" if fo.sparse else "dense",
            "states": fo.size}


def _check(entry: dict, system: System, settings: dict, *, periods: int, tol: float,
           method: str, rtol: float, info: dict) -> PointCheck:
    """Verify one point (``info`` receives the model description and the Jacobian kind)."""
    d = entry["data"]
    row = PointCheck(entry["index"], entry["label"], float(d.get("F", math.nan)),
                     float(d.get("amplitude", math.nan)), int(d.get("harmonics", -1)))
    X = entry["X"]
    if X is None or "omega" not in d:
        row.skipped, row.note = True, "no stored HB state (coefficients and omega)"
        return row
    X = np.asarray(X, dtype=float)
    if row.harmonics < 1:
        row.harmonics = (X.shape[0] - 1) // 2
    omega, xi = float(d["omega"]), float(d.get("xi", 0.0))
    sysp = _point_system(system, settings, entry["lam"])
    free = _is_free(settings, sysp, xi)
    epmc = free and abs(xi) > EPMC_NEGLIGIBLE * abs(omega)
    if not free:
        xi = 0.0
    row.kind = "EPMC" if epmc else ("free" if free else "forced")
    if d.get("linear_limit") or not np.any(X[1:]):
        row.skipped, row.note = True, "zero amplitude (an equilibrium or the linear limit)"
        return row
    model, Xm, dofs, leading, what = _integrable(sysp, X, omega)
    info.setdefault("model", what)
    mu, row.multiplier_source = _floquet(entry, sysp, X, omega, xi, free, epmc)
    unstable = mu > 1.0 + UNSTABLE
    if rtol * mu > 1e-2 * tol:
        row.multiplier, row.skipped = mu, True
        row.note = (f"not verifiable in time: unstable, a deviation grows x{mu:.2g} per "
                    f"period (the integrator's rtol {rtol:.0e} would reach 1e-2 tol within "
                    "one period)")
        return row
    row.periods = 1 if unstable else periods
    m = _measure(model, Orbit(Xm, omega), xi, dofs, leading, free, row.periods, method, rtol)
    row.steps = int(m.get("steps", 0))
    info.setdefault("jacobian", m.get("jacobian"))
    info.setdefault("states", m.get("states"))
    if "skip" in m:
        row.skipped, row.note = True, m["skip"]
        return row
    if "fail" in m:
        row.note = m["fail"]
        return row
    row.multiplier = mu
    g = max(1.0, mu)
    row.defect, row.distance = m["defect"], m["distance"]
    row.defect_velocity = m["defect_velocity"]
    row.frequency_error = m["frequency_error"]
    row.limit = tol * g ** row.periods
    row.ok = bool(row.defect <= tol * g and row.distance <= row.limit
                  and not (row.frequency_error > tol))
    notes = []
    if unstable:
        notes.append(f"unstable: one period, a deviation grows x{mu:.3g} per period")
    if epmc:
        notes.append(f"EPMC term integrated, xi = {xi:.3g} (the physical motion decays)")
    row.note = "; ".join(notes)
    return row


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
        Periods integrated from the HB state (default :data:`DEFAULT_PERIODS`); one for a
        point known to be unstable.
    tol
        The contract checked (default: the branch's ``tol``, else 1e-4).
    method
        ``"Radau"`` (default) or ``"BDF"`` (:func:`scipy.integrate.solve_ivp`).
    rtol
        Integrator tolerance (default ``min(1e-8, 1e-4 tol)``); ``atol`` is ``rtol`` times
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
    if tol is None:
        tol = settings.get("tol") or DEFAULT_TOL
    tol = number("tol", tol, positive=True)
    periods = DEFAULT_PERIODS if periods is None else integer("periods", periods, 1, 1000)
    rtol = min(RTOL_MAX, RTOL_FACTOR * tol) if rtol is None else number("rtol", rtol,
                                                                       positive=True)
    if rtol > 1e-2 * tol:
        raise ParameterError(f"rtol must be well below tol (<= 1e-2 tol = {1e-2 * tol:g}) so "
                             f"that the check measures the HB error, got {rtol:g}")
    from contband.analyses.integration import METHODS
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    chosen = select_points(points, entries)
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
