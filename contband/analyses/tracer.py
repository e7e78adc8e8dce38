"""One tracer for every analysis: continuation with an accuracy-controlled harmonic count.

The tracer drives a :class:`~contband.continuation._base.Continuer` over an HB problem
of :mod:`contband.analyses.problems` and keeps every point within a stated accuracy
(:class:`HarmonicControl`, docs/theory.md §5).

**The accuracy contract** (``harmonics="auto"``, tolerance ``tol``, default
:data:`DEFAULT_TOL`): at every point the *error estimate* is the change that admitting
more harmonics makes, measured as one Newton step of the problem with
:math:`H' = H + \\max(2, \\lfloor H/4\\rfloor)` harmonics from the zero-padded point, on
the hyperplane through the point normal to the branch (the pseudo-arclength corrector's
hyperplane, well posed at folds). The estimate is the largest of the relative changes of
the frequency, of the reported amplitude and of the Fourier coefficients (weighted by
the DOF scales). It measures the distance of the point to the branch with more
harmonics, including the feedback of the new harmonics on the retained ones through the
nonlinearity (near a resonance that feedback dominates: on the 20-DOF chain with 1 %
damping the error is up to 31 times :math:`\\varepsilon_2`, and the estimate is within a
factor 1.6 of it; studies/harmonic_accuracy/). The control then keeps
``error_estimate <= tol``:

* raise :math:`H` to :math:`H'` (re-converging the same point, repeated while
  needed, at most ``h_max``) when the estimate exceeds ``tol`` or would exceed it at the
  next point at its current growth rate (so that :math:`H` rises before the branch changes);
* verify by a full re-solve with :math:`H'` harmonics at every labelled point (fold,
  branch point, ...) and every ``verify_every`` points whose estimate is above a third
  of the tolerance (further below, a re-solve cannot change :math:`H`); when the answer
  moves by more than ``tol``, :math:`H` is raised (a labelled point is then located
  again with the new count, from the point before it);
* lower :math:`H` by ``max(1, H // 4)`` after ``patience`` points with an estimate below
  ``low * tol``, keeping the change only if the estimate stays below ``tol``.

Points where the contract cannot be kept are flagged (``tolerance_met`` False,
``accuracy_flag`` nonzero: :data:`ACCURACY_FLAGS`) and summarised in
``branch.settings["accuracy"]``. ``HarmonicControl.kl09()`` is [KL09]'s criterion
instead: :math:`\\varepsilon_2 \\le` ``eps2`` alone.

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

from contband._core import checks, interrupts, threads
from contband._core.errors import ContbandError, ModelError, ParameterError
from contband._core.linalg import bordered, factorize
from contband._core.status import Status
from contband.analyses.amplitude import peak, peak_location, span_peak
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

#: Default tolerance of the accuracy contract: relative error of frequency, amplitude and
#: Fourier coefficients.
DEFAULT_TOL = 1e-4

#: Meaning of the per-point ``accuracy_flag``.
ACCURACY_FLAGS = {
    0: "within the tolerance",
    1: "above the tolerance with the maximum number of harmonics h_max",
    2: "re-converging with more harmonics failed",
    3: "above the tolerance at a fixed harmonic count",
}


@dataclass(frozen=True)
class HarmonicControl:
    """Harmonic count: adapted to an accuracy tolerance, or fixed.

    Attributes
    ----------
    h_start
        Harmonics at the first point.
    h_min, h_max
        Range of the adaptive count ([KL09]: 4 to 32). ``h_min == h_max`` fixes it.
    tol
        Tolerance of the accuracy contract (``criterion="error"``: the relative error of
        frequency, amplitude and Fourier coefficients, see the module docstring) or of
        :math:`\\varepsilon_2` (``criterion="eps2"``). ``None``: no tolerance (a fixed
        count that only reports its error estimate).
    criterion
        ``"error"`` (the contract) or ``"eps2"`` ([KL09]'s criterion, :meth:`kl09`).
    low
        Lower the count only when the estimate is below ``low * tol``.
    patience
        Consecutive points below the lower threshold before lowering.
    verify_every
        Re-solve with more harmonics every this many points (and at every labelled
        point); 0 turns the verification off. Adaptive ``"error"`` control only.
    report_every
        Without a tolerance, estimate the error at every this many points (and at the
        labelled, first and last points); NaN elsewhere, which saves its cost.
    """

    h_start: int = 4
    h_min: int = 4
    h_max: int = 32
    tol: float | None = DEFAULT_TOL
    criterion: str = "error"
    low: float = 0.01
    patience: int = 5
    verify_every: int = 10
    report_every: int = 10

    def __post_init__(self) -> None:
        for name in ("h_start", "h_min", "h_max"):
            object.__setattr__(self, name, checks.integer(name, getattr(self, name), 1))
        object.__setattr__(self, "criterion", checks.text(
            "criterion", self.criterion, choices=("error", "eps2")))
        if self.tol is not None:
            object.__setattr__(self, "tol", checks.number(
                "eps2" if self.criterion == "eps2" else "tol", self.tol))
        object.__setattr__(self, "low", checks.number("low", self.low))
        for name in ("patience", "verify_every", "report_every"):
            object.__setattr__(self, name, checks.integer(
                name, getattr(self, name), 1 if name == "report_every" else 0))
        if not 1 <= self.h_min <= self.h_start <= self.h_max:
            raise ParameterError(
                f"harmonics must satisfy 1 <= h_min <= h_start <= h_max, got "
                f"{self.h_min}, {self.h_start}, {self.h_max}")
        if self.criterion not in ("error", "eps2"):
            raise ParameterError(f"criterion must be 'error' or 'eps2', got {self.criterion!r}")
        if self.tol is None and self.adaptive:
            raise ParameterError("an adaptive harmonic count needs a tolerance tol")
        if self.tol is not None and not (0 < self.tol < 1):
            name = "eps2" if self.criterion == "eps2" else "tol"
            raise ParameterError(f"{name} must satisfy 0 < {name} < 1, got {self.tol}")
        if not 0 < self.low < 1:
            raise ParameterError(f"low must satisfy 0 < low < 1, got {self.low}")
        for name in ("patience", "verify_every", "report_every"):
            v = getattr(self, name)
            if int(v) != v or v < (1 if name == "report_every" else 0):
                raise ParameterError(f"{name} must be an integer >= "
                                     f"{1 if name == 'report_every' else 0}, got {v!r}")

    @classmethod
    def fixed(cls, n_harmonics: int, tol: float | None = None,
              criterion: str = "error") -> HarmonicControl:
        """A fixed harmonic count; with ``tol`` every point is checked (and flagged)."""
        if isinstance(n_harmonics, bool) or int(n_harmonics) != n_harmonics or n_harmonics < 1:
            raise ParameterError(f"harmonics must be an integer >= 1, got {n_harmonics!r}")
        n = int(n_harmonics)
        return cls(h_start=n, h_min=n, h_max=n, tol=tol, criterion=criterion)

    @classmethod
    def kl09(cls, eps2: float = 0.1, h_min: int = 4, h_max: int = 32) -> HarmonicControl:
        """[KL09]'s criterion (§4.3): raise :math:`H` while :math:`\\varepsilon_2 >` ``eps2``.

        ``eps2 = 0.1`` is the paper's setting. In the terms of the contract it is loose:
        :math:`\\varepsilon_2` is about the frequency error of the Duffing backbone, but
        near a resonance the error is up to 31 times :math:`\\varepsilon_2` (20-DOF chain,
        1 % damping), and internal resonances of the string are missed (docs/theory.md §5).
        """
        return cls(h_start=h_min, h_min=h_min, h_max=h_max, tol=eps2, criterion="eps2")

    @property
    def adaptive(self) -> bool:
        """True when the harmonic count may change."""
        return self.h_min < self.h_max

    @property
    def checked(self) -> bool:
        """True when every point is assessed against a tolerance."""
        return self.tol is not None

    def raised(self, h: int, odd: bool = False) -> int:
        """Next larger harmonic count: :meth:`beyond`, at most ``h_max`` (``h``: none left)."""
        r = min(self.h_max, self.beyond(h, odd))
        if odd and r % 2 == 0 and r - 1 > h:
            r -= 1
        return r if r > h else h

    @staticmethod
    def beyond(h: int, odd: bool = False) -> int:
        """:math:`H' = H + \\max(2, \\lfloor H/4\\rfloor)`: the count the error is measured with.

        The error estimate is the change the next raise would make. With ``odd`` (a
        solution without even harmonics, e.g. an odd nonlinearity under odd forcing, whose
        even harmonics stay zero at any count) the count is rounded down to an odd one:
        an even count costs one more harmonic than the odd one below and is no more exact.
        """
        b = h + max(2, h // 4)
        return b - 1 if odd and b % 2 == 0 else b

    def lowered(self, h: int, odd: bool = False) -> int:
        """Next smaller harmonic count (odd where it can be, with ``odd``)."""
        low = max(self.h_min, h - max(1, h // 4))
        if odd and low % 2 == 0 and low - 1 >= self.h_min:
            low -= 1
        return low


#: Even harmonics below this fraction of the largest coefficient count as absent.
ODD_RTOL = 1e-12


def odd_only(problem, point: Point) -> bool:
    """Whether the solution at ``point`` has no even harmonics (cached in ``point.data``)."""
    if "_odd" not in point.data:
        x = problem.state(point.u, point.lam)[0]
        X = problem.hb_at(point.lam).coefficients(x)
        h = (X.shape[0] - 1) // 2
        even = [0] + [r for k in range(2, h + 1, 2) for r in (2 * k - 1, 2 * k)]
        top = float(np.max(np.abs(X))) if X.size else 0.0
        point.data["_odd"] = bool(top > 0 and np.max(np.abs(X[even])) <= ODD_RTOL * top)
    return point.data["_odd"]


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


def point_epsilon2(problem, point: Point) -> float:
    """ε2 of ``point`` (cached in ``point.data``: the harmonic control and the record share it)."""
    if "epsilon2" not in point.data or not np.isfinite(point.data["epsilon2"]):
        x, omega, xi = problem.state(point.u, point.lam)
        point.data["epsilon2"] = problem.hb_at(point.lam).epsilon2(x, omega, xi)
    return point.data["epsilon2"]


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


# -- the error estimate -------------------------------------------------------------------
def relative_changes(problem, z0: np.ndarray, z1: np.ndarray,
                     peak0=None) -> tuple[float, float, float]:
    """Relative changes of frequency, amplitude and coefficients from ``z0`` to ``z1``.

    ``z = [u, lam]`` of ``problem``; ``peak0`` is ``(amplitude, tau*, ...)`` of
    :func:`~contband.analyses.amplitude.peak_location` at ``z0`` if known. The change of
    the amplitude :math:`A = \\max_\\tau|q_r|` is its first-order change by the envelope
    theorem, :math:`\\mathrm{sign}\\,q_r(\\tau^*)\\,[1, \\cos k\\tau^*, \\sin k\\tau^*]\\cdot
    \\Delta X_r` (the changes measured here are of the order of the tolerance: the
    second-order term is below rounding). The coefficients are compared in the arclength
    units (divided by the DOF scales, so that e.g. pressures count like displacements).
    """
    n = problem.size
    x0, w0, _ = problem.state(z0[:n], z0[-1])
    x1, w1, _ = problem.state(z1[:n], z1[-1])
    hb0 = problem.hb_at(z0[-1])
    X0, X1 = hb0.coefficients(x0), hb0.coefficients(x1)
    ref = hb0.system.amplitude_dof()
    a0, tau = (peak_location(X0[:, ref])[:2] if peak0 is None else peak0[:2])
    k = np.arange(1, (X0.shape[0] - 1) // 2 + 1)
    basis = np.empty(X0.shape[0])
    basis[0] = 1.0
    basis[1::2], basis[2::2] = np.cos(k * tau), np.sin(k * tau)
    sign = 1.0 if basis @ X0[:, ref] >= 0 else -1.0
    da = sign * float(basis @ (X1[:, ref] - X0[:, ref]))
    d = 1.0 / np.asarray(hb0.system.dof_scale(), dtype=float)
    size = np.linalg.norm(X0 * d)
    freq = abs(abs(w1) - abs(w0)) / abs(w0) if w0 else 0.0
    amp = abs(da) / a0 if a0 > 0 else 0.0
    coef = float(np.linalg.norm((X1 - X0) * d) / size) if size > 0 else 0.0
    return float(freq), float(amp), coef


def resized_problem(holder: dict, problem, h: int):
    """``problem`` with ``h`` harmonics, cached per run (its discretization is reused)."""
    cache = holder.setdefault("by_harmonics", {})
    key = (id(problem.hb.system), h)
    if key not in cache:
        cache[key] = problem if problem.n_harmonics == h else problem.resized(h)
    return cache[key]


def more_harmonics(holder: dict, problem, point: Point, h_new: int, cont: Continuer | None):
    """The point with ``h_new`` harmonics, on the hyperplane through it normal to the branch.

    With ``cont`` the point is converged (Newton); without, one Newton step is taken
    (the error estimate). Returns ``(new_problem, z0, z)`` with ``z0`` the zero-padded
    point and ``z = [u, lam]`` at ``h_new`` harmonics; ``z`` is None when Newton fails.
    """
    new = resized_problem(holder, problem, h_new)
    u0 = problem.convert(point.u, new)
    t = np.append(problem.convert(point.tangent[:-1], new), point.tangent[-1])
    w = np.asarray(new.scale(u0), dtype=float)
    z0 = np.append(u0, point.lam)
    row = t * w * w
    if cont is not None:
        # start from the error estimate's Newton step when it was taken with h_new
        # harmonics: it lies on the same hyperplane, one iteration closer
        step = point.data.get("_step")
        start = step[1] if step is not None and step[0] == h_new else z0
        try:
            z, _ = cont._newton(new, start, row, w)
        except ParameterError:
            # the normal hyperplane left the parameter's range (a point on its bound, e.g.
            # velocity 0): converge at the point's parameter instead
            z, _ = cont._newton(new, z0, None, w)
        return new, z0, z
    j_u, j_lam = new.jacobian(u0, point.lam)
    r = new.residual(u0, point.lam)
    try:
        lu = factorize(bordered(j_u, np.asarray(j_lam), row), new)
        dz = lu.solve(-np.append(r, 0.0))
    except ContbandError:
        return new, z0, None
    z = z0 + dz
    return new, z0, (z if np.all(np.isfinite(z)) else None)


def estimate_error(holder: dict, problem, point: Point) -> float:
    """The error estimate of ``point`` (cached in ``point.data``; NaN if not available).

    One Newton step with :math:`H'` = :meth:`HarmonicControl.beyond` harmonics normal
    to the branch; ``point.data`` gets ``error_frequency``, ``error_amplitude``,
    ``error_coefficients`` and their maximum ``error_estimate``.
    """
    d = point.data
    if np.isfinite(d.get("error_estimate", np.nan)):
        return d["error_estimate"]
    if not hasattr(problem, "resized") or not np.isfinite(point.lam):
        d["error_estimate"] = math.nan
        return math.nan
    h2 = HarmonicControl.beyond(problem.n_harmonics, odd_only(problem, point))
    new, z0, z = more_harmonics(holder, problem, point, h2, None)
    if z is None:
        parts = (math.inf,) * 3
    else:
        d["_step"] = (h2, z)  # a re-solve with h2 harmonics starts here
        parts = relative_changes(new, z0, z, d.get("_peak"))  # the point's own peak
    d.update(error_frequency=parts[0], error_amplitude=parts[1], error_coefficients=parts[2],
             error_estimate=max(parts))
    return d["error_estimate"]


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
    run = _Run(holder, cont, control, branch, monitor)

    def ended(p: Point, prob) -> bool:
        """Whether the branch ends early at the recorded ``p`` (sets status and reason)."""
        verdict = monitor.check(p, prob, branch)
        if verdict is None:
            return False
        branch.status, branch.settings["reason"] = verdict
        res = p.data.get("_resonance")
        if res is not None and res.internal:
            branch.settings["resonance"] = res.record()
        log.info("branch '%s' ends: %s", branch.name, branch.message)
        return True

    def record(p: Point, prob) -> None:
        if interrupts.received() is not None:  # the command line is stopping the whole run
            raise KeyboardInterrupt
        p.data.update(point_data(prob, p))
        run.assess(p, prob, len(branch.points))
        if stability and np.isfinite(p.lam):
            fl = point_floquet(prob, p)
            p.data.update(stable=float(fl.stable), n_unstable=fl.n_unstable,
                          max_multiplier=float(np.max(np.abs(fl.multipliers)))
                          if fl.multipliers.size else math.nan,  # only trivial ones (1 DOF)
                          _multipliers=fl.multipliers)
            if fl.trivial.size:  # how far the removed "trivial" multipliers are from +1
                p.data["trivial_deviation"] = float(np.abs(fl.trivial - 1.0).max())
            if fl.model:  # e.g. the modal state model of a condensed fluid
                branch.settings["stability_model"] = fl.model
        p.data["elapsed"] = time.perf_counter() - started
        hook = getattr(prob, "accepted", None)  # optional: e.g. refresh a fold's borders
        if hook is not None and np.isfinite(p.lam):
            hook(p.u, p.lam)
        branch.points.append(p)
        holder["last"] = p
        run.count(p, prob)
        p.data["_control"] = run.snapshot()  # archived: an exact resume continues from it
        if sink is not None:
            sink.on_point(branch, p)
        if progress is not None:
            progress(len(branch.points) - 1, p)

    def switch(new_problem) -> None:
        holder["problem"] = new_problem
        holder["by_size"][new_problem.size] = new_problem
        plan.update(new_problem.size, new_problem.hb.sparse)

    with threads.solving(problem.size, problem.hb.sparse) as plan:
        try:
            new_segment = True
            if resumed is None:
                first = cont.start(problem, u0, lam0, direction) if start is None else start
                if first is None:
                    branch.status = Status.START_FAILED
                    return run.finish()
                first, problem, _ = run.adapt(problem, first, raised_only=True)
                switch(problem)
                record(first, problem)
                if ended(first, problem):
                    return run.finish()
            else:  # the stored restart point: the control's state and the next step
                stored = branch.points[-1]
                switch(problem)
                run.restore(stored.data["_control"], stored, problem)
                holder["last"] = stored
                first = dataclasses.replace(stored, ds=resumed.ds)
                new_segment = resumed.new_segment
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
                        record(p2, problem2)
                        if "_end_status" in p2.data:  # a terminal event point was resized
                            branch.status = p2.data["_end_status"]
                            return run.finish()
                        if ended(p2, problem2):
                            return run.finish()
                        problem, first, restarted = problem2, p2, True
                        switch(problem)
                        break
                    record(p, problem)
                    if "_end_status" not in p.data and ended(p, problem):
                        return run.finish()
                    if len(branch.points) >= budget:
                        branch.status = p.data.get("_end_status", Status.MAX_POINTS)
                        return run.finish()
                if not restarted:
                    branch.status = cont.status
                    return run.finish()
        except ModelError as exc:  # the model's own failure: say where, keep the branch
            if not branch.points:
                raise  # nothing to keep: refused at once
            last = branch.points[-1]
            shown = ", ".join(f"{k} = {last.data[k]:.6g}" for k in ("F", "amplitude")
                              if isinstance(last.data.get(k), float))
            where = (f"computing point {len(branch.points)}, after point "
                     f"{len(branch.points) - 1} ({shown or f'lam = {last.lam:.6g}'})")
            branch.settings["model_error"] = f"{exc} ({where})"
            log.info("branch %r: %s", branch.name, branch.settings["model_error"])
            branch.status = Status.MODEL_ERROR
            return run.finish()
        except KeyboardInterrupt:  # the command line says so in one line
            log.info("interrupted: keeping the %d finished points", len(branch.points))
            branch.status = Status.STOPPED_BY_USER
            return run.finish()


class _Run:
    """The harmonic control of one :func:`trace` run: assessment, decisions, summary."""

    def __init__(self, holder: dict, cont: Continuer, control: HarmonicControl,
                 branch: Branch, monitor: Monitor) -> None:
        self.holder, self.cont, self.control, self.branch = holder, cont, control, branch
        self.monitor = monitor
        self.below = 0  # consecutive points below low * tol
        self.since_check = 0  # points since the last verification
        self.previous = None  # (point, problem) of the last regular point
        self.last_value = math.nan  # the controlled value at the previous point
        self.computed: list = []  # the last two computed estimates (value, H)
        self.skipped = 0  # extrapolated estimates since the last computed one

    # -- per-point assessment -----------------------------------------------------------
    #: Far below the tolerance (estimates under ``tol`` times this) the estimate of a
    #: regular point is extrapolated geometrically from the last two computed ones, and
    #: computed again at least every :attr:`EXTRAPOLATE_MAX` points.
    EXTRAPOLATE_BELOW = 1e-2
    EXTRAPOLATE_MAX = 2
    #: Verify (re-solve with more harmonics) only points whose estimate exceeds this
    #: fraction of the tolerance: below it the re-solve cannot raise H.
    VERIFY_ABOVE = 1.0 / 3.0

    def _value(self, p: Point, problem) -> float:
        """The quantity the control compares with ``tol``."""
        if self.control.criterion == "eps2":
            return point_epsilon2(problem, p)
        d = p.data
        if "error_estimate" not in d and not p.label and self.control.adaptive:
            guess = self._extrapolated(problem)
            if guess is not None:
                d.update(error_estimate=guess, error_extrapolated=1.0)
                return guess
        return estimate_error(self.holder, problem, p)

    def _extrapolated(self, problem) -> float | None:
        """The geometric extrapolation of the computed estimates, when it is safe."""
        hist = self.computed
        if (len(hist) < 2 or self.skipped >= self.EXTRAPOLATE_MAX
                or hist[-1][1] != problem.n_harmonics or hist[-2][1] != problem.n_harmonics):
            return None
        (e1, _), (e2, _) = hist[-2:]
        if not (0 < e1 and 0 < e2 < self.control.tol * self.EXTRAPOLATE_BELOW):
            return None
        guess = e2 * max(1.0, e2 / e1) ** (self.skipped + 1)
        return guess if guess < self.control.tol * self.EXTRAPOLATE_BELOW else None

    def assess(self, p: Point, problem, index: int) -> None:
        """Record ``epsilon2``, the error estimate and the flags of a recorded point."""
        c = self.control
        if not np.isfinite(p.lam):  # the exact linear limit of a backbone
            p.data.setdefault("epsilon2", 0.0)
            p.data.setdefault("error_estimate", 0.0)
            return
        report = bool(p.label) or index % c.report_every == 0 or index == 0
        if (c.checked and c.criterion == "eps2") or report:
            point_epsilon2(problem, p)
        if c.checked and c.criterion == "error" and not report:
            self._value(p, problem)  # computed, or extrapolated far below the tolerance
        elif (c.checked and c.criterion == "error") or report:
            estimate_error(self.holder, problem, p)
        p.data.setdefault("epsilon2", math.nan)
        p.data.setdefault("error_estimate", math.nan)
        if not c.checked:
            return
        value = self._value(p, problem)
        if p.label == "BP" and self.previous is not None:  # see adapt: the neighbours'
            value = min(value, self._value(*self.previous))
        ok = bool(value <= c.tol) and not (p.data.get("verified_error", 0.0) > c.tol)
        flag = p.data.get("accuracy_flag", 0)
        if not ok and flag == 0:
            flag = 1 if c.adaptive else 3
        p.data.update(tolerance_met=ok if flag == 0 else False, accuracy_flag=int(flag))

    def count(self, p: Point, problem) -> None:
        """Bookkeeping after a point was recorded."""
        c = self.control
        value = p.data.get("error_estimate" if c.criterion == "error" else "epsilon2", np.nan)
        if c.checked:
            self.below = self.below + 1 if value < c.low * c.tol else 0
        self.since_check += 1
        if not p.label and np.isfinite(p.lam):
            self.last_value = value
            self.previous = (p, problem)
            if p.data.get("error_extrapolated"):
                self.skipped += 1
            elif np.isfinite(p.data.get("error_estimate", np.nan)):
                self.computed = self.computed[-1:] + [(p.data["error_estimate"],
                                                       problem.n_harmonics)]
                self.skipped = 0

    def snapshot(self) -> np.ndarray:
        """The control's state after the last recorded point, as floats (for a resume).

        ``[1, below, since_check, last_value, skipped, n_computed, e1, h1, e2, h2]``;
        the previous regular point is the restart point itself.
        """
        comp = list(self.computed[-2:])
        pad = [(0.0, 0.0)] * (2 - len(comp)) + [(float(e), float(h)) for e, h in comp]
        return np.array([1.0, self.below, self.since_check, self.last_value, self.skipped,
                         len(comp), *pad[0], *pad[1]], dtype=float)

    def restore(self, state: np.ndarray, point: Point, problem) -> None:
        """Continue with the state :meth:`snapshot` stored after the regular ``point``."""
        s = np.asarray(state, dtype=float)
        self.below, self.since_check = int(s[1]), int(s[2])
        self.last_value, self.skipped = float(s[3]), int(s[4])
        pairs = [(float(s[6]), int(s[7])), (float(s[8]), int(s[9]))]
        self.computed = pairs[2 - int(s[5]):]
        self.previous = (point, problem)

    def new_segment(self) -> None:
        """A restart after a change of H: the growth rate starts afresh."""
        self.last_value = math.nan
        self.computed, self.skipped = [], 0

    # -- decisions ------------------------------------------------------------------------
    def adapt(self, problem, point: Point, *, raised_only: bool):
        """Raise, verify or lower the harmonic count at ``point``.

        Returns ``(point, problem, replace_last)``: the same objects when nothing changes;
        otherwise the re-converged point and its problem, with ``replace_last`` True when
        a labelled point failed its verification and the previous point (the last one
        recorded) is replaced by its re-converged copy, from which the continuer finds
        the labelled point again.
        """
        c = self.control
        if not (c.adaptive and c.checked) or point.label == "BP":
            # a branch point is a singular point of the bordered system, where neither the
            # one-step estimate nor a re-solve is well posed: it has the accuracy of the
            # regular points around it, which are estimated and verified
            return point, problem, False
        value = self._value(point, problem)
        h = problem.n_harmonics
        growth = value / self.last_value if self.last_value > 0 else 1.0
        predicted = value * max(1.0, growth)
        # the growth test: only between regular points (a located point is not a step)
        ahead = (c.criterion == "error" and not raised_only and not point.label
                 and value > c.tol / 3 and predicted > c.tol)
        if h < c.h_max and (value > c.tol or ahead):
            if point.label and self.previous is not None:
                # locate the labelled point again with more harmonics, from the point before
                prev, prev_problem = self.previous
                moved = self._raise(prev_problem, prev)
                if moved[1] is not prev_problem:
                    return (*moved, True)
            best = self._raise(problem, point)
            if best[1] is not problem and self._behind(best):
                return self._step_back(problem, point)
            return (*best, False)
        if c.criterion == "error" and c.verify_every and not raised_only and (
                point.label or self.since_check >= c.verify_every):
            self.since_check = 0
            # far below the tolerance a re-solve cannot change H: the one-step estimate is
            # within a factor 1.6 of the converged change (module docstring)
            if value > self.VERIFY_ABOVE * c.tol:
                out = self._verify(problem, point)
                if out is not None:
                    return out
        if raised_only or self.below < c.patience or point.label or h <= c.h_min:
            return point, problem, False
        return (*self._lower(problem, point), False)

    def _raise(self, problem, point: Point):
        c = self.control
        best, h = (point, problem), problem.n_harmonics
        value = self._value(point, problem)
        first = True
        odd = odd_only(problem, point)
        while h < c.h_max and (value > c.tol or first):
            first = False
            h_new = c.raised(h, odd)
            if h_new <= h:  # no odd count left below h_max
                break
            moved = self._reconverge(best[1], best[0], h_new)
            if moved is None:
                log.warning("re-converging with %d harmonics failed; keeping %d", h_new, h)
                best[0].data["accuracy_flag"] = 2
                break
            best, h = moved, h_new
            value = self._value(best[0], best[1])
        self.below = 0
        res = self.monitor.diagnose(best[1], best[0]) if best[0] is not point else None
        if res is not None and res.internal:
            seen = self.branch.settings.setdefault("resonances", [])
            if not any(r["harmonic"] == res.harmonic and r["mode"] == res.mode for r in seen):
                seen.append(dict(res.record(), index=len(self.branch.points)))
            log.info("harmonics raised to %d (error estimate %.2e): %s", h, value,
                     res.describe())
        else:
            log.info("harmonics raised to %d (error estimate %.2e)", h, value)
        return best

    def _behind(self, moved) -> bool:
        """Whether a re-converged point lies behind the previous regular point.

        Re-converging on the hyperplane normal to the branch can land on another part of
        the branch with more harmonics when the fewer-harmonic branch has gone past one
        of its features (e.g. a fold in the parameter, near V = 1): the point then lies
        behind the last recorded one, and continuing from it would retrace the branch.
        """
        if self.previous is None:
            return False
        new_point, new = moved
        prev, prev_problem = self.previous
        zp = np.append(prev_problem.convert(prev.u, new), prev.lam)
        tp = np.append(prev_problem.convert(prev.tangent[:-1], new), prev.tangent[-1])
        w = np.asarray(new.scale(zp[:-1]), dtype=float)
        zn = np.append(new_point.u, new_point.lam)
        return float(np.dot(tp * w * w, zn - zp)) <= 0.0

    def _step_back(self, problem, point: Point):
        """Raise H at the previous regular point instead (it replaces the last recorded).

        Used when raising H at ``point`` landed behind the previous point
        (:meth:`_behind`). If the previous point is not the last recorded one, or raising
        H there fails too, ``point`` is kept with its harmonics and flagged.
        """
        prev, prev_problem = self.previous
        if self.branch.points and self.branch.points[-1] is prev:
            moved = self._raise(prev_problem, prev)
            if moved[1] is not prev_problem:
                log.info("more harmonics moved the point behind the previous one (another "
                         "part of the branch): raising them at the previous point")
                return (*moved, True)
        log.warning("re-converging with more harmonics than %d jumped to another part of the "
                    "branch; keeping %d", problem.n_harmonics, problem.n_harmonics)
        point.data["accuracy_flag"] = 2
        return point, problem, False

    def _verify(self, problem, point: Point):
        """Full re-solve with more harmonics; ``None`` when the point stands."""
        c = self.control
        h = problem.n_harmonics
        odd = odd_only(problem, point)
        h_new = c.raised(h, odd) if c.raised(h, odd) > h else c.beyond(h, odd)
        new, z0, z = more_harmonics(self.holder, problem, point, h_new, self.cont)
        if z is None:
            point.data["accuracy_flag"] = 2
            return None
        err = max(relative_changes(new, z0, z, point.data.get("_peak")))
        point.data["verified_error"] = err
        if err <= c.tol or c.raised(h, odd) <= h:
            return None
        log.info("verification with %d harmonics moved the point by %.2e: raising H", h_new, err)
        self.below = 0
        if point.label and self.previous is not None:
            prev, prev_problem = self.previous
            moved = self._reconverge(prev_problem, prev, h_new)
            if moved is not None:
                return (*moved, True)
        return (*self._point_at(problem, new, z, point), False)

    def _lower(self, problem, point: Point):
        c = self.control
        h_new = c.lowered(problem.n_harmonics, odd_only(problem, point))
        if h_new >= problem.n_harmonics:
            return point, problem
        moved = self._reconverge(problem, point, h_new)
        if moved is None or self._value(moved[0], moved[1]) > c.tol:
            return point, problem
        log.info("harmonics lowered to %d", h_new)
        self.below = 0
        return moved

    def _reconverge(self, problem, point: Point, h_new: int):
        """``(point, problem)`` converged with ``h_new`` harmonics, normal to the branch."""
        new, _, z = more_harmonics(self.holder, problem, point, h_new, self.cont)
        if z is None:
            return None
        return self._point_at(problem, new, z, point)

    def _point_at(self, problem, new, z: np.ndarray, point: Point):
        """A :class:`Point` of ``new`` at ``z``, from ``point`` of ``problem``."""
        n = new.size
        w = np.asarray(new.scale(z[:n]), dtype=float)
        t_old = np.append(problem.convert(point.tangent[:-1], new), point.tangent[-1])
        t, det = self.cont._tangent(new, z[:n], z[-1], t_old, w)
        p = Point(z[:n], float(z[-1]), t, point.s, point.iterations, point.ds, det, point.label)
        if "_end_status" in point.data:
            p.data["_end_status"] = point.data["_end_status"]
        return p, new

    def finish(self) -> Branch:
        """Estimate the last point if needed; summarise the accuracy; record the counters."""
        branch, cont, c = self.branch, self.cont, self.control
        if branch.points:
            last = branch.points[-1]
            prob = self.holder["by_size"].get(last.u.size)
            if prob is not None and np.isfinite(last.lam) \
                    and not np.isfinite(last.data.get("error_estimate", np.nan)):
                point_epsilon2(prob, last)
                estimate_error(self.holder, prob, last)
        branch.settings["counters"] = {"n_residual": cont.n_residual,
                                       "n_jacobian": cont.n_jacobian,
                                       "n_factorizations": cont.n_factorizations}
        # continuation-layer records (failed event evaluations and locations), see
        # Continuer.iterate; kept apart from the harmonic control's flags below
        if cont.issues:
            branch.settings["issues"] = list(cont.issues)
        flagged = [i for i, p in enumerate(branch.points) if p.data.get("accuracy_flag", 0)]
        at_max = any(p.data.get("harmonics") == c.h_max and p.data.get("accuracy_flag") == 1
                     for p in branch.points)
        summary = {"tol": c.tol, "criterion": c.criterion, "checked": c.checked,
                   "met": c.checked and not flagged, "flagged": flagged,
                   "h_max_reached": bool(at_max)}
        est = [p.data.get("error_estimate", np.nan) for p in branch.points]
        est = [e for e in est if np.isfinite(e)]
        summary["max_error_estimate"] = max(est) if est else math.nan
        if flagged:
            reasons = sorted({ACCURACY_FLAGS[branch.points[i].data["accuracy_flag"]]
                              for i in flagged})
            summary["note"] = (f"{len(flagged)} of {len(branch.points)} points miss the "
                               f"tolerance {c.tol:g} ({'; '.join(reasons)}); see the "
                               "columns tolerance_met and accuracy_flag")
            if at_max:
                summary["note"] += f"; raise h_max (now {c.h_max})"
            log.warning("branch '%s': %s", branch.name, summary["note"])
        elif c.checked:
            summary["note"] = f"every point within the tolerance {c.tol:g}"
        else:
            summary["fixed_harmonics"] = c.h_start
            summary["note"] = (f"fixed H = {c.h_start} with no tolerance: the error estimate "
                               f"is only reported, at every {c.report_every}th and every "
                               "labelled point (harmonics='auto' keeps it below "
                               f"{DEFAULT_TOL:g})")
        branch.settings["accuracy"] = summary
        sink = branch.context.pop("sink", None)  # the archive writer, if any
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
