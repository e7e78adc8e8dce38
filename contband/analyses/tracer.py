"""One tracer for every analysis: continuation with an accuracy-controlled harmonic count.

The tracer drives a :class:`~contband.continuation._base.Continuer` over an HB problem
of :mod:`contband.analyses.problems` and keeps every point within a stated accuracy
(:class:`HarmonicControl`, docs/theory.md §5).

The accuracy contract and its settings are in
:mod:`~contband.analyses.harmonic_control`, the error estimate in
:mod:`~contband.analyses.error_estimate` and the control's decisions along one run in
:mod:`~contband.analyses.control_run`; this module holds the trace loop, the per-point
record and the events it adds (amplitude maximum, period doubling, Neimark-Sacker).

Every change of :math:`H` restarts the continuer from the re-converged point, with the
tangent padded to the new size (zero padding of a Fourier series is exact), so the
branch is continuous through changes of :math:`H`. Per point the tracer records the
harmonic count, :math:`\\varepsilon_2`, the error estimate, frequency, amplitudes and
EPMC damping.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from contband._core import interrupts, scope, threads
from contband._core.errors import ModelError, ParameterError
from contband._core.status import Status
from contband.analyses.amplitude import peak, peak_location, span_peak
from contband.analyses.control_run import ControlRun
from contband.analyses.error_estimate import estimate_error as estimate_error  # the old path
from contband.analyses.error_estimate import more_harmonics as more_harmonics  # the old path
from contband.analyses.error_estimate import point_epsilon2 as point_epsilon2  # the old path
from contband.analyses.error_estimate import relative_changes as relative_changes  # old path
from contband.analyses.error_estimate import resized_problem as resized_problem  # old path
from contband.analyses.harmonic_control import ACCURACY_FLAGS as ACCURACY_FLAGS  # old path
from contband.analyses.harmonic_control import DEFAULT_TOL as DEFAULT_TOL  # the old path
from contband.analyses.harmonic_control import ODD_RTOL as ODD_RTOL  # the old path
from contband.analyses.harmonic_control import HarmonicControl as HarmonicControl  # old path
from contband.analyses.harmonic_control import odd_only as odd_only  # the old path
from contband.analyses.limits import Limits, Monitor
from contband.analyses.resonance import resonance_jump
from contband.analyses.stability import floquet
from contband.continuation._base import Continuer, Event
from contband.continuation.branch import Branch, Point
from contband.continuation.natural import NaturalParameter
from contband.continuation.options import NewtonOptions, StepOptions
from contband.continuation.pseudo_arclength import PseudoArclength

log = logging.getLogger("contband")

#: Continuers selectable by name (an instance is accepted as well).
CONTINUERS: dict[str, type[Continuer]] = {"palc": PseudoArclength, "natural": NaturalParameter}


def make_continuer(continuer, step: StepOptions | None, newton: NewtonOptions | None,
                   events: list[Event]) -> Continuer:
    """Build a continuer from a registered name or pass an instance through.

    An instance keeps its own ``step`` and ``newton`` options (those of the analysis
    apply to a continuer built from a name).
    """
    if isinstance(continuer, Continuer):
        # a copy: the caller's instance keeps its own events for the next analysis
        cont = copy.copy(continuer)
        cont.events = list(continuer.events) + events
        cont.issues = []
        return cont
    if continuer not in CONTINUERS:
        raise ParameterError(
            f"unknown continuer {continuer!r}; valid: {', '.join(CONTINUERS)} "
            "or a Continuer instance")
    cont = CONTINUERS[continuer](step=step, newton=newton)
    cont.events = cont.events + events
    return cont


def point_data(problem, point: Point) -> dict:
    """Per-point results: frequency, amplitudes, EPMC damping, harmonic count."""
    hb = problem.hb_at(point.lam)  # parameter problems: the system at this point
    system = hb.system
    x, omega, xi = problem.state(point.u, point.lam)
    X = hb.coefficients(x)
    scale = system.amplitude_scale()
    # omega < 0 is the same motion run backwards in tau: the frequency is |omega|
    # (continuation in velocity passes omega = 0 at the divergence of the string)
    data = {
        "omega": float(omega),
        "frequency": abs(float(omega)),
        "F": abs(float(omega)) / system.frequency_scale(),
        "amplitude": (point.data["_peak"][0] if "_peak" in point.data
                      else peak(X[:, system.amplitude_dof()])) / scale,
        "harmonics": hb.n_harmonics,
        "xi": float(xi),
        "damping_ratio": float(xi / (2.0 * abs(omega))) if omega else 0.0,
        "_x": X.copy(),
    }
    span = system.span_dofs()
    if span is not None:
        data["amplitude_span"] = span_peak(X, span) / scale
    for name in ("velocity",):
        if name in system.p:
            data[name] = float(system.p[name])
    return data


@dataclass
class Progress:
    """Default progress reporter: one line per point through ``logging`` (or a callable)."""

    every: int = 1
    sink: Callable[[str], None] | None = None

    def __call__(self, i: int, point: Point) -> None:
        """Report point ``i``."""
        if i % self.every:
            return
        d = point.data
        line = (f"{i:5d} {point.label or '  ':2s} F={d.get('F', np.nan):.6g} "
                f"A={d.get('amplitude', np.nan):.4g} H={d.get('harmonics', 0):2d} "
                f"err={d.get('error_estimate', np.nan):.1e} "
                f"eps2={d.get('epsilon2', np.nan):.1e} it={point.iterations} ds={point.ds:.2e}")
        (self.sink or log.info)(line)


def amplitude_maximum_event(holder: dict, system) -> Event:
    """Amplitude maximum (AM): :math:`dA/ds` changes sign from + to - along the branch.

    With :math:`\\tau^*` the phase of the peak, :math:`A = |q_r(\\tau^*)|` and (envelope
    theorem) :math:`dA/ds = \\mathrm{sign}\\,q_r(\\tau^*) \\sum_k (\\cos k\\tau^*\\,
    \\dot a_{k,r} + \\sin k\\tau^*\\,\\dot b_{k,r})` from the tangent; located like a fold.
    Minima of the amplitude are not labelled.
    """
    ref, n = system.amplitude_dof(), system.n_dof

    def slope(p: Point) -> float:
        X = p.u[: (p.u.size // n) * n].reshape(-1, n)[:, ref]
        T = p.tangent[: X.size * n].reshape(-1, n)[:, ref]
        h = (X.size - 1) // 2
        amp, tau, _ = peak_location(X)
        p.data["_peak"] = (amp, tau)  # the record's amplitude
        k = np.arange(1, h + 1)
        qt = X[0] + X[1::2] @ np.cos(k * tau) + X[2::2] @ np.sin(k * tau)
        dq = T[0] + T[1::2] @ np.cos(k * tau) + T[2::2] @ np.sin(k * tau)
        return float(np.sign(qt) * dq)

    def classify(p: Point) -> str | None:
        last = holder.get("last")
        if last is None:
            return "AM"
        return "AM" if p.data.get("amplitude", _amp(p)) >= last.data.get("amplitude", 0.0) \
            else None

    def _amp(p):
        return peak(p.u[: (p.u.size // n) * n].reshape(-1, n)[:, ref]) / system.amplitude_scale()

    return Event("AM", slope, classify=classify)


def trace(problem, u0: np.ndarray, lam0: float, *, control: HarmonicControl,
          continuer="palc", step: StepOptions | None = None,
          newton: NewtonOptions | None = None, events: list[Event] | None = None,
          direction=1.0, progress: Callable[[int, Point], None] | None = None,
          name: str = "branch", first_points: list[Point] | None = None,
          stability: bool = False, start: Point | None = None,
          amplitude_maximum: bool = False, sink=None, limits: Limits | None = None) -> Branch:
    """Continue ``problem`` from ``(u0, lam0)`` with harmonic control; return the branch.

    The start (or the resumed state) is here; the record of each point, the segments
    between changes of :math:`H` and the ends of the run are methods of the run's shared
    state (``_Tracing``), the decisions of
    :class:`~contband.analyses.control_run.ControlRun`.

    Parameters
    ----------
    problem
        An HB problem of :mod:`contband.analyses.problems` at ``control.h_start``.
    u0, lam0
        Initial guess (corrected at fixed ``lam0``).
    control
        Harmonic count control.
    continuer
        ``"palc"``, ``"natural"`` or a :class:`Continuer` instance.
    events
        Extra events (e.g. the end of the requested range, made terminal).
    direction
        Initial direction: sign of the parameter change or a tangent.
    progress
        Called as ``progress(index, point)`` for every accepted point.
    first_points
        Points to put before the computed ones (e.g. the exact linear limit).
    start
        A converged point with its tangent to start from instead of correcting
        ``(u0, lam0)`` (used by branch switching).
    stability
        Compute Floquet multipliers (Hill's method) at every point, record ``stable``,
        ``n_unstable`` and the multipliers, and detect and locate period-doubling (PD)
        and Neimark-Sacker (NS) bifurcations.
    amplitude_maximum
        Locate the maxima of the reported amplitude along the branch and label them
        ``"AM"`` (forced responses).
    sink
        Observer of the run, e.g. :class:`contband.io.archive.ArchiveWriter`:
        ``sink.on_start(branch)`` before the first point (it may return a stored state
        to resume from: ``points``, ``start``, ``n_harmonics``, ``max_points``),
        ``sink.on_point(branch, point)`` for each point recorded, and
        ``sink.on_end(branch)`` when the branch ends.
    limits
        Budgets and end rules (:class:`~contband.analyses.limits.Limits`: time budget,
        internal-resonance folds, stalls); the harmonic budget is ``control.h_max``.
    """
    holder = {"problem": problem, "by_size": {problem.size: problem}}
    n_given = len(first_points or [])
    if step is not None and step.max_points < n_given + 1:
        raise ParameterError(f"max_points must be >= {n_given + 1} here (the exact linear "
                             f"limit and the first computed point), got {step.max_points}")
    events = list(events or [])
    user_events = list(events)
    if stability:
        events += stability_events(holder)
    if amplitude_maximum:
        events.append(amplitude_maximum_event(holder, problem.hb.system))
    cont = make_continuer(continuer, step, newton, events)
    cont.step_check = resonance_jump  # a step never jumps over a resonance tongue
    branch = Branch(name=name, points=list(first_points or []))
    branch.settings.update(system=problem.hb.system.metadata(),
                           discretization=problem.hb.metadata(),
                           continuer=type(cont).__name__, step=vars_of(cont.step),
                           newton=vars_of(cont.newton))
    started = time.perf_counter()
    branch.context.update(holder=holder, control=control, continuer=continuer, step=step,
                          newton=newton, events=user_events, stability=stability, sink=sink)
    # -- sink hook (archive streaming and resume, contband.io.archive) ----------------
    resumed = sink.on_start(branch) if sink is not None else None
    if resumed is not None:  # continue a stored run from its exact restart state
        branch.points = list(resumed.points)
        if resumed.n_harmonics != problem.n_harmonics:
            problem = problem.resized(resumed.n_harmonics)
            holder["problem"] = problem
            holder["by_size"][problem.size] = problem
    # -- end of sink hook ---------------------------------------------------------------
    monitor = Monitor(limits or Limits(), control, cont.step.ds, holder)
    run = ControlRun(holder, cont, control, branch, monitor)
    tr = _Tracing(holder, cont, branch, run, monitor, sink, progress, stability, started)
    with scope.run(), threads.solving(problem.size, problem.hb.sparse) as plan:
        tr.plan = plan
        try:
            new_segment = True
            if resumed is None:
                first = cont.start(problem, u0, lam0, direction) if start is None else start
                if first is None:
                    branch.status = Status.START_FAILED
                    return run.finish()
                first, problem, _ = run.adapt(problem, first, raised_only=True)
                tr.switch(problem)
                tr.record(first, problem)
                if tr.ended(first, problem):
                    return run.finish()
            else:  # the stored restart point: the control's state and the next step
                stored = branch.points[-1]
                tr.switch(problem)
                run.restore(stored.data["_control"], stored, problem)
                holder["last"] = stored
                first = dataclasses.replace(stored, ds=resumed.ds)
                new_segment = resumed.new_segment
            return tr.segments(problem, first, new_segment)
        except ModelError as exc:  # the model's own failure: say where, keep the branch
            if not branch.points:
                raise  # nothing to keep: refused at once
            return tr.model_error(exc)
        except KeyboardInterrupt:  # the command line says so in one line
            log.info("interrupted: keeping the %d finished points", len(branch.points))
            branch.status = Status.STOPPED_BY_USER
            return run.finish()


class _Tracing:
    """The state one :func:`trace` run shares: record a point, end the branch, restart."""

    def __init__(self, holder, cont, branch, run, monitor, sink, progress, stability,
                 started) -> None:
        self.holder, self.cont, self.branch, self.run = holder, cont, branch, run
        self.monitor, self.sink, self.progress = monitor, sink, progress
        self.stability, self.started = stability, started
        self.plan = None  # the thread plan of the run (threads.solving)

    def ended(self, p: Point, prob) -> bool:
        """Whether the branch ends early at the recorded ``p`` (sets status and reason)."""
        branch = self.branch
        verdict = self.monitor.check(p, prob, branch)
        if verdict is None:
            return False
        branch.status, branch.settings["reason"] = verdict
        if self.monitor.go_on:  # e.g. a finer mesh, where the mesh ended the branch
            branch.settings["go_on"] = list(self.monitor.go_on)
        if self.monitor.rule:  # a resonance of the mesh: "cluster" or "takeover"
            branch.settings["end_rule"] = self.monitor.rule
        res = p.data.get("_resonance")
        if res is not None and (res.internal or res.unresolved):
            branch.settings["resonance"] = res.record()
        log.info("branch '%s' ends: %s", branch.name, branch.message)
        return True

    def record(self, p: Point, prob) -> None:
        """Complete the data of the accepted ``p`` and append it to the branch."""
        branch, run, sink = self.branch, self.run, self.sink
        if interrupts.received() is not None:  # the command line is stopping the whole run
            raise KeyboardInterrupt
        p.data.update(point_data(prob, p))
        run.assess(p, prob, len(branch.points))
        if self.stability and np.isfinite(p.lam):
            fl = point_floquet(prob, p)
            p.data.update(stable=float(fl.stable), n_unstable=fl.n_unstable,
                          max_multiplier=float(np.max(np.abs(fl.multipliers)))
                          if fl.multipliers.size else math.nan,  # only trivial ones (1 DOF)
                          _multipliers=fl.multipliers)
            if fl.trivial.size:  # how far the removed "trivial" multipliers are from +1
                p.data["trivial_deviation"] = float(np.abs(fl.trivial - 1.0).max())
            if fl.model:  # e.g. the modal state model of a condensed fluid
                branch.settings["stability_model"] = fl.model
        p.data["elapsed"] = time.perf_counter() - self.started
        hook = getattr(prob, "accepted", None)  # optional: e.g. refresh a fold's borders
        if hook is not None and np.isfinite(p.lam):
            hook(p.u, p.lam)
        branch.points.append(p)
        self.holder["last"] = p
        run.count(p, prob)
        p.data["_control"] = run.snapshot()  # archived: an exact resume continues from it
        if sink is not None:
            sink.on_point(branch, p)
        if self.progress is not None:
            self.progress(len(branch.points) - 1, p)

    def switch(self, new_problem) -> None:
        """Continue with ``new_problem`` (a new harmonic count): caches and thread plan."""
        self.holder["problem"] = new_problem
        self.holder["by_size"][new_problem.size] = new_problem
        self.plan.update(new_problem.size, new_problem.hb.sparse)

    def segments(self, problem, first: Point, new_segment: bool) -> Branch:
        """Continue from ``first`` until the branch ends, restarting at each change of H."""
        cont, branch, run, sink = self.cont, self.branch, self.run, self.sink
        # max_points counts every point of the branch (the first, a linear-limit point
        # and located special points included), over all restarts (changes of H)
        budget = cont.step.max_points
        while True:
            restarted = False
            remaining = budget - len(branch.points)
            if remaining < 1:
                branch.status = Status.MAX_POINTS
                return run.finish()
            cont.step = dataclasses.replace(cont.step, max_points=remaining)
            if new_segment:
                run.new_segment()
            new_segment = True
            for p in cont.iterate(problem, first):
                p2, problem2, replace_last = run.adapt(problem, p, raised_only=False)
                if problem2 is not problem:
                    if replace_last:  # a special point is located again from here
                        branch.points.pop()
                        if sink is not None:
                            sink.on_rewind(branch)
                    self.record(p2, problem2)
                    if "_end_status" in p2.data:  # a terminal event point was resized
                        branch.status = p2.data["_end_status"]
                        return run.finish()
                    if self.ended(p2, problem2):
                        return run.finish()
                    problem, first, restarted = problem2, p2, True
                    self.switch(problem)
                    break
                self.record(p, problem)
                if "_end_status" not in p.data and self.ended(p, problem):
                    return run.finish()
                if len(branch.points) >= budget:
                    branch.status = p.data.get("_end_status", Status.MAX_POINTS)
                    return run.finish()
            if not restarted:
                branch.status = cont.status
                return run.finish()

    def model_error(self, exc: ModelError) -> Branch:
        """End the branch at a failure of the model, saying where (the points are kept)."""
        branch = self.branch
        last = branch.points[-1]
        shown = ", ".join(f"{k} = {last.data[k]:.6g}" for k in ("F", "amplitude")
                          if isinstance(last.data.get(k), float))
        where = (f"computing point {len(branch.points)}, after point "
                 f"{len(branch.points) - 1} ({shown or f'lam = {last.lam:.6g}'})")
        branch.settings["model_error"] = f"{exc} ({where})"
        log.info("branch %r: %s", branch.name, branch.settings["model_error"])
        branch.status = Status.MODEL_ERROR
        return self.run.finish()


#: A backbone point counts as conservative when :math:`|\\xi| \\le` this times :math:`|\\omega|`.
EPMC_NEGLIGIBLE = 1e-8


def point_floquet(problem, point: Point):
    """Floquet multipliers of ``point`` of ``problem`` (cached in ``point.data``).

    Forced points and conservative backbone points (:math:`\\xi \\approx 0`) use the
    variational equation of the solution itself; autonomous ones drop their trivial
    multipliers. On a *dissipative* backbone the solution is periodic only because of
    the EPMC term :math:`-\\xi M_\\xi\\dot q`, which also drives every less damped
    mode (e.g. the band's longitudinal modes, which do not radiate: there
    :math:`|\\mu| = e^{(\\xi - c/m)T/2}`). The multipliers recorded there are those of the
    physical variational equation (:math:`\\xi = 0`) about the EPMC orbit
    ("frozen amplitude"); it has no trivial multipliers. Condensed fluid models switch
    to their state model inside :func:`~contband.analyses.stability.floquet`.
    """
    fl = point.data.get("_floquet")
    if fl is None:
        x, omega, xi = problem.state(point.u, point.lam)
        hb = problem.hb_at(point.lam)
        if problem.autonomous and abs(xi) > EPMC_NEGLIGIBLE * abs(omega):
            fl = floquet(hb, x, omega, 0.0)
        else:
            fl = floquet(hb, x, omega, xi, autonomous=problem.autonomous)
        point.data["_floquet"] = fl
    return fl


def stability_events(holder: dict, tol: float = 1e-6) -> list[Event]:
    """Event for period doubling (PD) and Neimark-Sacker (NS) bifurcations.

    It triggers when the number of unstable multipliers (:math:`|\\mu| > 1 + \\text{tol}`)
    changes between two points, is located by bisection, and is classified by the
    argument of the multiplier closest to the unit circle at the located point: near
    :math:`\\pi` -> PD, complex -> NS; near 0 the change is a fold or branch point, which
    the continuer labels itself (the event is then discarded).
    """

    def n_unstable(p: Point) -> float:
        return float(point_floquet(holder["problem"], p).n_unstable)

    def classify(p: Point) -> str | None:
        mu = point_floquet(holder["problem"], p).multipliers
        crit = mu[np.argmin(np.abs(np.abs(mu) - 1.0))]
        arg = abs(np.angle(crit))
        p.data["critical_multiplier"] = complex(crit)
        if arg > np.pi - 0.05:
            return "PD"
        if arg > 0.05:
            return "NS"
        return None

    return [Event("PD/NS", n_unstable, discrete=True, classify=classify)]


def vars_of(options) -> dict:
    """Fields of a frozen options dataclass as a plain dict."""
    return dict(vars(options))
