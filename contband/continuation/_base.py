"""The :class:`Continuer` contract and the machinery all continuers share.

A continuer follows the solution curve of :math:`R(u, \\lambda) = 0` of a
:class:`~contband._core.protocols.ContinuationProblem`. It is an iterator: ``iterate``
yields converged :class:`~contband.continuation.branch.Point` objects one by one, and
``run`` collects them into a :class:`~contband.continuation.branch.Branch`. Expected
numerical failure (no convergence with the smallest step, a singular Jacobian) ends the
branch with a :class:`~contband._core.status.Status`, keeping every point computed.

A problem may declare ``lam_bounds``, the closed interval of the parameter in which it
can be evaluated (e.g. a physical parameter's allowed range). Continuers never evaluate
it outside: a step that would leave the interval lands on its bound instead (a corrector
at the fixed bound value), and the branch ends there with ``Status.LEFT_DOMAIN``.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from contband._core.checks import instance, number, optional, show
from contband._core.errors import ParameterError, SingularJacobianError
from contband._core.linalg import Factorization, bordered
from contband._core.protocols import ContinuationProblem
from contband._core.status import Status
from contband.continuation.branch import Branch, Point
from contband.continuation.options import NewtonOptions, StepOptions

log = logging.getLogger("contband")


@dataclass(frozen=True)
class Event:
    """A scalar test function whose sign change marks a special point.

    Attributes
    ----------
    label
        Label given to the located point (``"LP"``, ``"BP"``, ``"EP"``, ...).
    function
        ``function(point) -> float``; a sign change between consecutive points
        triggers location.
    terminal
        End the branch at the located point.
    continuous
        The function is continuous (secant location); otherwise only its sign
        is meaningful (bisection).
    discrete
        Trigger on any change of the (integer-valued) function, not only a sign change;
        located by bisection (e.g. the number of unstable Floquet multipliers).
    classify
        Optional ``classify(located_point) -> label or None``; ``None`` discards the
        event (e.g. a stability change already labelled as a fold).
    end_status
        The branch status when this terminal event ends it (e.g. ``LEFT_DOMAIN`` for a
        bound behind the start, so that ``success`` means the requested end was reached).
    """

    label: str
    function: Callable[[Point], float]
    terminal: bool = False
    continuous: bool = True
    discrete: bool = False
    classify: Callable[[Point], str | None] | None = None
    #: Status of the branch when this (terminal) event ends it.
    end_status: Status = Status.REACHED_END


def fold_event() -> Event:
    """Limit point (fold): the parameter component of the tangent changes sign."""
    return Event("LP", lambda p: float(p.tangent[-1]))


def branch_point_event() -> Event:
    """Simple branch point: the determinant of the augmented Jacobian changes sign."""
    return Event("BP", lambda p: float(p.det_sign), continuous=False)


def parameter_bound_event(bound: float, label: str = "EP",
                          end_status: Status = Status.REACHED_END) -> Event:
    """Terminal event when the parameter crosses ``bound``."""
    return Event(label, lambda p: float(p.lam - bound), terminal=True, end_status=end_status)


class Continuer(ABC):
    """Abstract continuer.

    To implement a continuer:

    1. implement :meth:`_step_impl`, which from the current point and step size
       proposes and corrects a new point, returning it or ``None`` on failure;
    2. use :meth:`_newton` and :meth:`_tangent` for the linear algebra, so that
       counters and failure handling are shared.

    The base class owns step-size control, event detection and location, and the
    bookkeeping (``n_residual``, ``n_jacobian``, ``n_factorizations``).

    Parameters
    ----------
    step
        Step control (:class:`StepOptions`); unset fields take
        :data:`~contband.continuation.options.GENERIC_STEP`.
    newton
        Corrector settings (:class:`NewtonOptions`).
    events
        Test functions to monitor; by default folds and branch points.
    locate_tol
        Relative tolerance (of the step) to which special points are located.
    """

    def __init__(
        self,
        step: StepOptions | None = None,
        newton: NewtonOptions | None = None,
        events: list[Event] | None = None,
        locate_tol: float = 1e-8,
    ) -> None:
        step = optional(instance, "step", step, StepOptions)
        newton = optional(instance, "newton", newton, NewtonOptions)
        if events is not None:
            if isinstance(events, (str, bytes, dict)) or not hasattr(events, "__iter__"):
                raise ParameterError(f"events must be a list of Event, got {show(events)}")
            events = [instance(f"events[{i}]", e, Event) for i, e in enumerate(events)]
        self.step = (step or StepOptions()).merged()
        self.newton = newton or NewtonOptions()
        self.events = [fold_event(), branch_point_event()] if events is None else list(events)
        self.locate_tol = number("locate_tol", locate_tol, positive=True, hi=0.5)
        self.n_residual = self.n_jacobian = self.n_factorizations = 0
        self.status = Status.RUNNING
        self._last_lu: Factorization | None = None
        #: The bound of ``problem.lam_bounds`` the last corrector tried to cross, or None.
        self._crossed: float | None = None
        #: Records of what the events could not do (see :meth:`iterate`), in order.
        self.issues: list[dict] = []

    # -- shared linear algebra ------------------------------------------------------
    def _jac(self, problem: ContinuationProblem, u, lam):
        self.n_jacobian += 1
        return problem.jacobian(u, lam)

    def _factor(self, a, problem=None) -> Factorization:
        self.n_factorizations += 1
        # optional protocol members: blocks the factorization may eliminate on their own,
        # an ordering of the unknowns in which the Jacobian is banded
        return Factorization(a, getattr(problem, "factor_blocks", None), overwrite=True,
                             order=getattr(problem, "factor_order", None))

    def _tangent(self, problem, u, lam, ref: np.ndarray, w: np.ndarray):
        """Unit tangent at ``(u, lam)`` oriented along ``ref``; also the det sign.

        Solves :math:`[J_u\\ J_\\lambda;\\ (W r)^T] t = [0; 1]` and normalises
        :math:`\\|t\\|_W = 1` (Allgower & Georg, ch. 2).
        """
        j_u, j_lam = self._jac(problem, u, lam)
        lu = self._factor(bordered(j_u, np.asarray(j_lam), ref * w * w), problem)
        rhs = np.zeros(problem.size + 1)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        t /= np.linalg.norm(t * w)
        if np.dot(t * w, ref * w) < 0:
            t = -t
        return t, lu.det_sign

    def _newton(self, problem, z0: np.ndarray, row: np.ndarray | None, w: np.ndarray):
        """Newton on :math:`R(z) = 0` plus the linear constraint ``row @ (z - z0) = 0``.

        With ``row = None`` the parameter is held fixed (natural corrector).
        Returns ``(z, iterations)`` or ``(None, iterations)`` on failure; the last
        factorization of ``[J; row]`` is kept in ``self._last_lu`` (it is reused for the
        tangent, which saves one Jacobian and one factorization per step).
        """
        n = problem.size
        z = z0.copy()
        fixed = row is None
        if fixed:
            row = np.zeros(n + 1)
            row[-1] = 1.0
        lo, hi = lam_bounds(problem)
        prev = math.inf
        growing = 0
        for it in range(1, self.newton.max_iter + 1):
            if not lo <= z[-1] <= hi:  # never evaluate outside the problem's domain
                self._crossed = lo if z[-1] < lo else hi
                return None, it
            self.n_residual += 1
            # the Jacobian first: a problem may keep the residual it computed with it
            j_u, j_lam = self._jac(problem, z[:n], z[-1])
            r = problem.residual(z[:n], z[-1])
            if not np.all(np.isfinite(r)):
                return None, it
            try:
                lu = self._factor(bordered(j_u, np.asarray(j_lam), row), problem)
            except SingularJacobianError:
                return None, it
            g = 0.0 if fixed else float(row @ (z - z0))
            dz = lu.solve(-np.append(r, g))
            z = z + dz
            if fixed:
                z[-1] = z0[-1]  # exactly (the solve leaves rounding, e.g. -4e-34 at a bound)
            size = np.linalg.norm(dz * w)
            if not np.isfinite(size):
                return None, it
            if size <= self.newton.tol * (1.0 + np.linalg.norm(z * w)):
                if not lo <= z[-1] <= hi:
                    self._crossed = lo if z[-1] < lo else hi
                    return None, it
                self._last_lu = lu
                return z, it
            growing = growing + 1 if size > prev else 0
            if growing >= 3:
                return None, it
            prev = size
        return None, self.newton.max_iter

    # -- iteration ---------------------------------------------------------------------
    @abstractmethod
    def _step_impl(self, problem, point: Point, ds: float, w: np.ndarray):
        """Predict and correct one step of size ``ds`` from ``point``.

        Returns ``(new_point, iterations)``; ``new_point`` is ``None`` on failure.
        """

    def start(self, problem, u0: np.ndarray, lam0: float, direction=1.0) -> Point | None:
        """Correct ``(u0, lam0)`` at fixed parameter and build the first point.

        ``direction`` is ``+1``/``-1`` (increasing/decreasing parameter) or a full
        vector of size ``n + 1`` giving the initial orientation.
        """
        w = np.asarray(problem.scale(u0), dtype=float)
        z, it = self._newton(problem, np.append(u0, lam0), None, w)
        if z is None:
            return None
        n = problem.size
        if np.ndim(direction) == 0:
            ref = np.zeros(n + 1)
            ref[-1] = float(direction)
        else:
            ref = np.asarray(direction, dtype=float)
        try:
            t, det = self._tangent(problem, z[:n], z[-1], ref / (w * w) if np.ndim(direction) == 0
                                   else ref, w)
        except SingularJacobianError:
            return None
        return Point(z[:n], float(z[-1]), t, 0.0, it, 0.0, det)

    def iterate(self, problem, first: Point) -> Iterator[Point]:
        """Yield points after ``first`` (which is not yielded) until the branch ends.

        Special points found by the events are located and yielded with their label
        in sequence. ``self.status`` tells why iteration stopped.

        Nothing an event could not do is dropped silently: a located point carries
        ``data["location_converged"]`` (1.0, or 0.0 when the location stopped before
        ``locate_tol``, e.g. because the corrector failed next to a singular point) and
        ``data["location_error"]`` (the final bracket as a fraction of the step); an
        event whose value could not be evaluated at a point (an exception or a
        non-finite value), whose sign change could therefore not be tested over the
        neighbouring steps, and a sign change that could not be located at all are
        appended to :attr:`issues` as dicts with ``kind`` (``"event_failed"``,
        ``"location_failed"``, ``"location_not_converged"``), ``event``, ``s``,
        ``lam`` and ``detail``.
        """
        opts = self.step
        w = np.asarray(problem.scale(first.u), dtype=float)
        self.status = Status.RUNNING
        ds = first.ds if first.ds > 0 else opts.ds
        ds = min(max(ds, opts.ds_min), opts.ds_max)
        point = first
        values = {id(e): self._event_value(e, point) for e in self.events}
        count = 0
        while True:
            self._crossed = None
            new, it = self._step_impl(problem, point, ds, w)
            boundary = False
            if new is None and self._crossed is not None:
                # the step would leave the domain: land on the bound instead
                bound = self._crossed
                new, it = self._land(problem, point, bound, ds, w)
                boundary = new is not None
                if not boundary:
                    self._crossed = bound
            if new is None or _angle(point.tangent, new.tangent, w) > opts.max_angle:
                why = (f"Newton did not converge in {it} iterations" if new is None
                       else "the tangent turned too much")
                if self._crossed is not None:
                    why = f"the step left the domain at parameter {self._crossed:.6g}"
                if ds * opts.shrink < opts.ds_min:
                    log.warning("%s at ds=%.3g; the minimum step is reached, the branch ends",
                                why, ds)
                    self.status = (Status.LEFT_DOMAIN if self._crossed is not None
                                   else Status.STEP_TOO_SMALL)
                    return
                log.info("step rejected: %s at ds=%.3g; retrying with ds=%.3g",
                         why, ds, ds * opts.shrink)
                ds *= opts.shrink
                continue
            if not boundary:
                new.s = point.s + ds
                new.ds = ds
            ds_used = new.ds
            stop = False
            # events: locate each sign change between point and new
            found = []
            for e in self.events:
                v = self._event_value(e, new)
                v0 = values[id(e)]
                if v0 is None or v is None:
                    changed = False
                elif e.discrete:
                    changed = v != v0
                else:
                    changed = v0 != 0 and np.sign(v) != np.sign(v0)
                if changed:
                    hit = self._locate(problem, point, ds_used, e, v0, w, v)
                    if hit is None:
                        self._issue("location_failed", e, new,
                                    f"{e.label}: the sign change between s = {point.s:.6g} "
                                    f"and {new.s:.6g} could not be located (no converged "
                                    "trial point)")
                    if hit is not None and e.classify is not None:
                        hit.label = e.classify(hit) or ""
                    if hit is not None and hit.label:
                        if not hit.data.get("location_converged", 1.0):
                            self._issue("location_not_converged", e, hit,
                                        f"{hit.label} located only to "
                                        f"{hit.data['location_error']:.2e} of the step "
                                        f"(locate_tol = {self.locate_tol:g})")
                        found.append((hit.s, e, hit))
                values[id(e)] = v
            found.sort(key=lambda f: f[0])
            end = None
            for _, e, hit in found:
                if e.terminal:
                    hit.data["_end_status"] = e.end_status
                yield hit
                if e.terminal:
                    stop, end = True, e.end_status
                    break
            if stop:
                self.status = end
                return
            if boundary:
                log.info("the branch reached the bound %.6g of the parameter's domain", new.lam)
                new.data["_end_status"] = Status.LEFT_DOMAIN
                yield new
                self.status = Status.LEFT_DOMAIN
                return
            yield new
            count += 1
            point = new
            if count >= opts.max_points:
                self.status = Status.MAX_POINTS
                return
            ds = self._next_step(ds, it)

    def _land(self, problem, point: Point, bound: float, ds: float, w: np.ndarray):
        """A point at the parameter value ``bound``, reached within the step ``ds``.

        Tangent predictor to :math:`\\lambda` = ``bound`` and a corrector at fixed
        :math:`\\lambda`; ``(None, iterations)`` if the bound is not ahead along the tangent
        within ``ds`` or the corrector fails. The point is labelled ``"EP"``.
        """
        n = problem.size
        t = point.tangent
        dlam = bound - point.lam
        if t[-1] == 0.0 or dlam == 0.0 or np.sign(dlam) != np.sign(t[-1]):
            return None, 0
        length = dlam / t[-1]  # arclength of the predictor (the tangent is W-normalised)
        if length > ds:
            return None, 0
        zp = np.append(point.u + length * t[:n], bound)
        z, it = self._newton(problem, zp, None, w)
        if z is None:
            return None, it
        try:
            tn, det = self._tangent(problem, z[:n], z[-1], t, w)
        except SingularJacobianError:
            return None, it
        step = float(np.linalg.norm((z - np.append(point.u, point.lam)) * w))
        return Point(z[:n], float(bound), tn, point.s + step, it, step, det, "EP"), it

    def _next_step(self, ds: float, iterations: int) -> float:
        opts = self.step
        if iterations < opts.target_iterations:
            ds *= opts.growth
        elif iterations > opts.target_iterations + 2:
            ds *= opts.shrink
        return min(max(ds, opts.ds_min), opts.ds_max)

    def _locate(self, problem, point: Point, ds: float, event: Event, v0: float, w,
                v1: float | None = None):
        """Locate the zero of ``event`` within the step ``ds`` (Illinois, or bisection).

        ``v0`` and ``v1`` are the event's values at the step's two ends; the first trial
        is then already a secant step. The returned point carries
        ``data["location_converged"]`` and ``data["location_error"]`` (the final
        bracket over ``ds``); ``None`` when no trial point converged.
        """
        lo, hi = 0.0, ds
        f_lo, f_hi = v0, (None if v1 is None or event.discrete else v1)
        best = None
        side = 0

        def done(pt, converged: bool):
            if pt is not None:
                pt.data["location_converged"] = 1.0 if converged else 0.0
                pt.data["location_error"] = (hi - lo) / ds
            return pt

        for _ in range(60):
            if f_hi is None or not event.continuous or event.discrete:
                s = 0.5 * (lo + hi)
            else:
                s = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                if not lo < s < hi:
                    s = 0.5 * (lo + hi)
            trial, _ = self._step_impl(problem, point, s, w)
            if trial is None:
                return done(best, False)
            trial.s = point.s + s
            trial.ds = s
            trial.label = event.label
            f = self._event_value(event, trial)
            if f is None:
                return done(best, False)
            if event.discrete:
                if f == v0:
                    lo = s
                else:
                    hi, best = s, trial  # keep the first point with the new value
                if (hi - lo) <= self.locate_tol * ds:
                    return done(best if best is not None else trial, True)
                continue
            best = trial
            if f == 0.0 or (hi - lo) <= self.locate_tol * ds or (
                    event.continuous and abs(f) <= 1e-14 * max(abs(v0), 1.0)):
                return done(best, True)
            if np.sign(f) == np.sign(f_lo):
                lo, f_lo = s, f
                if side == -1 and f_hi is not None:
                    f_hi *= 0.5  # Illinois modification
                side = -1
            else:
                hi, f_hi = s, f
                if side == 1:
                    f_lo *= 0.5
                side = 1
        return done(best, False)

    def _event_value(self, event: Event, point: Point) -> float | None:
        """``event.function(point)`` as a finite float, or None (recorded in :attr:`issues`)."""
        try:
            v = float(event.function(point))
        except (ArithmeticError, ValueError) as exc:
            self._issue("event_failed", event, point, f"{event.label}: {exc}")
            return None
        if not np.isfinite(v):
            self._issue("event_failed", event, point, f"{event.label}: value {v}")
            return None
        return v

    def _issue(self, kind: str, event: Event, point: Point, detail: str) -> None:
        self.issues.append({"kind": kind, "event": event.label, "s": float(point.s),
                            "lam": float(point.lam), "detail": detail})
        log.warning("%s", detail)

    def run(self, problem, u0: np.ndarray, lam0: float, direction=1.0,
            name: str = "branch") -> Branch:
        """Correct the start point and continue; return the :class:`Branch`."""
        branch = Branch(name=name)
        first = self.start(problem, u0, lam0, direction)
        if first is None:
            branch.status = Status.START_FAILED
            return branch
        branch.points.append(first)
        try:
            for p in self.iterate(problem, first):
                branch.points.append(p)
            branch.status = self.status
        except KeyboardInterrupt:
            branch.status = Status.STOPPED_BY_USER
        if self.issues:
            branch.settings["issues"] = list(self.issues)
        return branch


def lam_bounds(problem) -> tuple[float, float]:
    """The problem's optional ``lam_bounds`` (closed domain of the parameter), else the reals."""
    bounds = getattr(problem, "lam_bounds", None)
    return (-math.inf, math.inf) if bounds is None else (float(bounds[0]), float(bounds[1]))


def _angle(t0: np.ndarray, t1: np.ndarray, w: np.ndarray) -> float:
    c = float(np.dot(t0 * w, t1 * w))
    return math.acos(max(-1.0, min(1.0, c)))
