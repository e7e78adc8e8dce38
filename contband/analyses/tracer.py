"""One tracer for every analysis: continuation with an ε2-adaptive harmonic count.

The tracer drives a :class:`~contband.continuation._base.Continuer` over an HB problem
of :mod:`contband.analyses.problems`. After each accepted point it evaluates the
truncation estimate :math:`\\varepsilon_2`
(:meth:`~contband.discretizations.harmonic_balance.HarmonicBalance.epsilon2`):

* :math:`\\varepsilon_2 > \\text{tol}`: raise :math:`H` (``H -> H + max(2, H // 2)``, at most
  ``h_max``), re-converge the same point at fixed parameter, repeat while needed;
* :math:`\\varepsilon_2 < \\text{tol} \\cdot \\text{low}` for ``patience`` consecutive
  points: lower :math:`H` by ``max(1, H // 4)`` (at least ``h_min``), keeping the change
  only if the re-converged point still satisfies the tolerance (hysteresis; a point
  where H was just raised is never lowered).

Every change restarts the continuer from the re-converged point, with the tangent
padded to the new size (zero padding of a Fourier series is exact), so the branch is
continuous through changes of :math:`H`. Per point the tracer records the
harmonic count, :math:`\\varepsilon_2`, frequency, amplitudes and EPMC damping.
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

from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.analyses.stability import floquet
from contband.continuation._base import Continuer, Event
from contband.continuation.branch import Branch, Point
from contband.continuation.natural import NaturalParameter
from contband.continuation.options import NewtonOptions, StepOptions
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import synthesize

log = logging.getLogger("contband")

#: Continuers selectable by name (an instance is accepted as well).
CONTINUERS: dict[str, type[Continuer]] = {"palc": PseudoArclength, "natural": NaturalParameter}


@dataclass(frozen=True)
class HarmonicControl:
    """Harmonic count: fixed, or adapted to keep :math:`\\varepsilon_2` below ``eps2``.

    Attributes
    ----------
    h_start
        Harmonics at the first point.
    h_min, h_max
        Range of the adaptive count ([KL09]: 4 to 32). ``h_min == h_max`` fixes it.
    eps2
        Tolerance of :math:`\\varepsilon_2` ([KL09] §4.3 uses 0.1).
    low
        Lower the count only when :math:`\\varepsilon_2 <` ``low * eps2``.
    patience
        Consecutive points below the lower threshold before lowering.
    """

    h_start: int = 4
    h_min: int = 4
    h_max: int = 32
    eps2: float = 0.1
    low: float = 0.01
    patience: int = 5

    def __post_init__(self) -> None:
        if not 1 <= self.h_min <= self.h_start <= self.h_max:
            raise ParameterError(
                f"harmonics must satisfy 1 <= h_min <= h_start <= h_max, got "
                f"{self.h_min}, {self.h_start}, {self.h_max}")
        if not self.eps2 > 0:
            raise ParameterError(f"eps2 must be > 0, got {self.eps2}")
        if not 0 < self.low < 1:
            raise ParameterError(f"low must satisfy 0 < low < 1, got {self.low}")

    @classmethod
    def fixed(cls, n_harmonics: int) -> HarmonicControl:
        """A fixed harmonic count (ε2 is still recorded)."""
        if int(n_harmonics) != n_harmonics or n_harmonics < 1:
            raise ParameterError(f"harmonics must be an integer >= 1, got {n_harmonics!r}")
        n = int(n_harmonics)
        return cls(h_start=n, h_min=n, h_max=n, eps2=math.inf)

    @property
    def adaptive(self) -> bool:
        """True when the harmonic count may change."""
        return self.h_min < self.h_max

    def raised(self, h: int) -> int:
        """Next larger harmonic count."""
        return min(self.h_max, h + max(2, h // 2))

    def lowered(self, h: int) -> int:
        """Next smaller harmonic count."""
        return max(self.h_min, h - max(1, h // 4))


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
        return cont
    if continuer not in CONTINUERS:
        raise ParameterError(
            f"unknown continuer {continuer!r}; valid: {', '.join(CONTINUERS)} "
            "or a Continuer instance")
    cont = CONTINUERS[continuer](step=step, newton=newton)
    cont.events = cont.events + events
    return cont


def peak(X: np.ndarray) -> float:
    """:math:`\\max_\\tau |q(\\tau)|` of a scalar Fourier series (rows :math:`a_0, a_1, b_1, ...`).

    A grid search is refined by Newton iterations on :math:`q'(\\tau) = 0`, so the
    result is exact to rounding, not to the grid spacing.
    """
    X = np.asarray(X).reshape(-1, 1)
    h = (X.shape[0] - 1) // 2
    tau = np.linspace(0.0, 2.0 * np.pi, 16 * (2 * h + 1), endpoint=False)
    q = synthesize(X, tau)[:, 0]
    t = tau[int(np.argmax(np.abs(q)))]
    for _ in range(8):
        d1 = synthesize(X, t, 1)[0]
        d2 = synthesize(X, t, 2)[0]
        if d2 == 0.0:
            break
        step = d1 / d2
        t -= step
        if abs(step) < 1e-15:
            break
    return float(max(abs(synthesize(X, t)[0]), np.max(np.abs(q))))


def point_epsilon2(problem, point: Point) -> float:
    """ε2 of ``point`` (cached in ``point.data``: the harmonic control and the record share it)."""
    if "epsilon2" not in point.data:
        x, omega, xi = problem.state(point.u, point.lam)
        point.data["epsilon2"] = problem.hb_at(point.lam).epsilon2(x, omega, xi)
    return point.data["epsilon2"]


def point_data(problem, point: Point) -> dict:
    """Per-point results: frequency, amplitudes, EPMC damping, harmonic count, ε2."""
    hb = problem.hb_at(point.lam)  # parameter problems: the system at this point
    system = hb.system
    x, omega, xi = problem.state(point.u, point.lam)
    X = hb.coefficients(x)
    ref = system.amplitude_dof()
    scale = system.amplitude_scale()
    # omega < 0 is the same motion run backwards in tau: the frequency is |omega|
    # (continuation in velocity passes omega = 0 at the divergence of the string)
    data = {
        "omega": float(omega),
        "frequency": abs(float(omega)),
        "F": abs(float(omega)) / system.frequency_scale(),
        "amplitude": peak(X[:, ref]) / scale,
        "harmonics": hb.n_harmonics,
        "epsilon2": point_epsilon2(problem, point),
        "xi": float(xi),
        "damping_ratio": float(xi / (2.0 * abs(omega))) if omega else 0.0,
        "_x": X.copy(),
    }
    span = system.span_dofs()
    if span is not None:
        tau = np.linspace(0.0, 2.0 * np.pi, 8 * (2 * hb.n_harmonics + 1), endpoint=False)
        data["amplitude_span"] = float(np.max(np.abs(synthesize(X[:, span], tau)))) / scale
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
                f"eps2={d.get('epsilon2', np.nan):.2e} it={point.iterations} ds={point.ds:.2e}")
        (self.sink or log.info)(line)


def trace(problem, u0: np.ndarray, lam0: float, *, control: HarmonicControl,
          continuer="palc", step: StepOptions | None = None,
          newton: NewtonOptions | None = None, events: list[Event] | None = None,
          direction=1.0, progress: Callable[[int, Point], None] | None = None,
          name: str = "branch", first_points: list[Point] | None = None,
          stability: bool = False, start: Point | None = None, sink=None) -> Branch:
    """Continue ``problem`` from ``(u0, lam0)`` with harmonic control; return the branch.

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
    sink
        Observer of the run, e.g. :class:`contband.io.archive.ArchiveWriter`:
        ``sink.on_start(branch)`` before the first point (it may return a stored state
        to resume from: ``points``, ``start``, ``n_harmonics``, ``max_points``),
        ``sink.on_point(branch, point)`` for each point recorded, and
        ``sink.on_end(branch)`` when the branch ends.
    """
    holder = {"problem": problem, "by_size": {problem.size: problem}}
    events = list(events or [])
    user_events = list(events)
    if stability:
        events += stability_events(holder)
    cont = make_continuer(continuer, step, newton, events)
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
        start = resumed.start
        if resumed.n_harmonics != problem.n_harmonics:
            problem = problem.resized(resumed.n_harmonics)
        cont.step = dataclasses.replace(cont.step, max_points=resumed.max_points)
    # -- end of sink hook ---------------------------------------------------------------

    def record(p: Point, prob) -> None:
        p.data.update(point_data(prob, p))
        if stability and np.isfinite(p.lam):
            fl = point_floquet(prob, p)
            p.data.update(stable=float(fl.stable), n_unstable=fl.n_unstable,
                          max_multiplier=float(np.max(np.abs(fl.multipliers))),
                          _multipliers=fl.multipliers)
            if fl.model:  # e.g. the modal state model of a condensed fluid
                branch.settings["stability_model"] = fl.model
        p.data["elapsed"] = time.perf_counter() - started
        branch.points.append(p)
        if sink is not None:
            sink.on_point(branch, p)
        if progress is not None:
            progress(len(branch.points) - 1, p)

    try:
        first = cont.start(problem, u0, lam0, direction) if start is None else start
        if first is None:
            branch.status = Status.START_FAILED
            return _finish(branch, cont)
        first, problem = _adapt(problem, first, cont, control, raised_only=True)
        holder["problem"] = problem
        holder["by_size"][problem.size] = problem
        record(first, problem)
        below = 0
        budget = cont.step.max_points  # over all restarts (changes of H)
        n_before = len(branch.points)
        while True:
            restarted = False
            remaining = budget - (len(branch.points) - n_before)
            if remaining < 1:
                branch.status = Status.MAX_POINTS
                return _finish(branch, cont)
            cont.step = dataclasses.replace(cont.step, max_points=remaining)
            for p in cont.iterate(problem, first):
                p2, problem2 = _adapt(problem, p, cont, control, raised_only=False,
                                      allow_lower=below >= control.patience and not p.label)
                if problem2 is not problem:
                    below = 0
                    record(p2, problem2)
                    if "_end_status" in p.data:  # a terminal event point was resized
                        branch.status = p.data["_end_status"]
                        return _finish(branch, cont)
                    problem, first, restarted = problem2, p2, True
                    holder["problem"] = problem
                    holder["by_size"][problem.size] = problem
                    break
                record(p, problem)
                eps2 = p.data["epsilon2"]
                below = below + 1 if eps2 < control.low * control.eps2 else 0
            if not restarted:
                branch.status = cont.status
                return _finish(branch, cont)
    except KeyboardInterrupt:
        log.warning("interrupted: keeping the %d finished points", len(branch.points))
        branch.status = Status.STOPPED_BY_USER
        return _finish(branch, cont)


def _finish(branch: Branch, cont: Continuer) -> Branch:
    """Record the continuer's work counters on the branch (and tell the sink)."""
    branch.settings["counters"] = {"n_residual": cont.n_residual, "n_jacobian": cont.n_jacobian,
                                   "n_factorizations": cont.n_factorizations}
    sink = branch.context.pop("sink", None)
    if sink is not None:
        sink.on_end(branch)
    return branch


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


def _adapt(problem, point: Point, cont: Continuer, control: HarmonicControl, *,
           raised_only: bool, allow_lower: bool = False):
    """Raise (or lower) the harmonic count at ``point``; return the point and its problem."""
    if not control.adaptive:
        return point, problem
    eps2 = point_epsilon2(problem, point)
    h = problem.n_harmonics
    if eps2 > control.eps2 and h < control.h_max:
        best = (point, problem)
        while eps2 > control.eps2 and h < control.h_max:
            h_new = control.raised(h)
            moved = _move(best[1], best[0], cont, h_new)
            if moved is None:
                log.warning("re-converging with %d harmonics failed; keeping %d", h_new, h)
                break
            best = moved
            h = h_new
            eps2 = point_epsilon2(best[1], best[0])
        log.info("harmonics raised to %d (eps2 = %.2e)", h, eps2)
        return best
    if raised_only or not allow_lower or h <= control.h_min:
        return point, problem
    h_new = control.lowered(h)
    moved = _move(problem, point, cont, h_new)
    if moved is None:
        return point, problem
    if point_epsilon2(moved[1], moved[0]) > control.eps2:
        return point, problem
    log.info("harmonics lowered to %d", h_new)
    return moved


def _move(problem, point: Point, cont: Continuer, h_new: int):
    """Re-converge ``point`` with ``h_new`` harmonics at fixed parameter."""
    new = problem.resized(h_new)
    u = problem.convert(point.u, new)
    z, it = cont._newton(new, np.append(u, point.lam), None, new.scale(u))
    if z is None:
        return None
    n = new.size
    t_old = np.append(problem.convert(point.tangent[:-1], new), point.tangent[-1])
    t, det = cont._tangent(new, z[:n], z[-1], t_old, new.scale(u))
    p = Point(z[:n], float(z[-1]), t, point.s, it, point.ds, det, point.label)
    return p, new
