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

import numpy as np

from contband._core.checks import instance, integer, number, optional, show
from contband._core.errors import ParameterError, SingularJacobianError
from contband._core.linalg import Factorization
from contband._core.status import Status
from contband.continuation.branch import Branch, Point

# the corrector's chord rules and the events were defined here: their old import path
from contband.continuation.chord import (  # noqa: F401
    BORDERLINE,
    POLISH,
    REJECT,
    _borderline,
    _contracted,
    _converged,
    _newton_count,
    _refresh,
)
from contband.continuation.corrector import Corrector, lam_bounds  # noqa: F401
from contband.continuation.events import (  # noqa: F401
    Event,
    EventLocation,
    branch_point_event,
    fold_event,
    parameter_bound_event,
)
from contband.continuation.options import NewtonOptions, StepOptions

log = logging.getLogger("contband")


class Continuer(Corrector, EventLocation, ABC):
    """Abstract continuer.

    To implement a continuer:

    1. implement :meth:`_step_impl`, which from the current point and step size
       proposes and corrects a new point, returning it or ``None`` on failure;
    2. use :meth:`_newton` and :meth:`_tangent` for the linear algebra, so that
       counters and failure handling are shared.

    The base class owns step-size control, event detection and location
    (:class:`~contband.continuation.events.EventLocation`), the corrector
    (:class:`~contband.continuation.corrector.Corrector`) and the bookkeeping
    (``n_residual``, ``n_jacobian``, ``n_factorizations``).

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
        #: Factorizations kept at recent points for chord steps (see :meth:`_reused`).
        self._kept: list = []
        #: Newton iterations the last chord corrector stands for (step control), or None.
        self._step_iterations: int | None = None
        #: Inside an event location (its trial steps start from kept factorizations).
        self._locating = False
        #: The bound of ``problem.lam_bounds`` the last corrector tried to cross, or None.
        self._crossed: float | None = None
        #: Records of what the events could not do (see :meth:`iterate`), in order.
        self.issues: list[dict] = []
        #: Optional ``step_check(problem, point, new) -> str | None``: a reason to reject the
        #: converged step from ``point`` to ``new`` (it is retried with a smaller step), e.g.
        #: a step that jumped over a narrow feature of the branch.
        self.step_check: Callable | None = None

    # -- iteration ---------------------------------------------------------------------
    @abstractmethod
    def _step_impl(self, problem, point: Point, ds: float, w: np.ndarray):
        """Predict and correct one step of size ``ds`` from ``point``.

        Returns ``(new_point, iterations)``; ``new_point`` is ``None`` on failure.
        """

    def start(self, problem, u0: np.ndarray, lam0: float, direction=1.0,
              fix: int | None = None) -> Point | None:
        """Correct ``(u0, lam0)`` at fixed parameter and build the first point.

        ``direction`` is ``+1``/``-1`` (increasing/decreasing parameter) or a full
        vector of size ``n + 1`` giving the initial orientation. ``fix`` holds the
        unknown ``u0[fix]`` at its value instead of the parameter (which is then solved
        for, e.g. where a free vibration of given frequency starts at zero amplitude); a
        scalar ``direction`` then orients the tangent along that unknown. Returns None
        when the corrector fails or the tangent's system is singular.
        """
        w = np.asarray(problem.scale(u0), dtype=float)
        n = problem.size
        k = n if fix is None else integer("fix", fix, 0, n - 1)
        row = None
        if fix is not None:
            row = np.zeros(n + 1)
            row[k] = 1.0
        z, it = self._newton(problem, np.append(u0, lam0), row, w)
        if z is None:
            return None
        if np.ndim(direction) == 0:
            ref = np.zeros(n + 1)
            ref[k] = float(direction)
        else:
            ref = np.asarray(direction, dtype=float)
        try:
            t, det = self._tangent(problem, z[:n], z[-1], ref / (w * w) if np.ndim(direction) == 0
                                   else ref, w)
        except SingularJacobianError:
            return None
        return Point(z[:n], float(z[-1]), t, 0.0, it, 0.0, det)

    def correct(self, problem, z0: np.ndarray, row: np.ndarray | None = None,
                w: np.ndarray | None = None) -> tuple[np.ndarray | None, int]:
        """Newton on :math:`R(z) = 0` plus ``row @ (z - z0) = 0`` from ``z0 = [u, lam]``.

        The public corrector for callers outside a continuation (a start, a re-solve with
        another discretization): ``row = None`` holds the parameter fixed; ``w`` are the
        weights of the unknowns (default ``problem.scale(u)``). Returns ``(z, iterations)``,
        ``z`` None when Newton fails; the counters and the chord rules are the
        continuation's own.
        """
        z0 = np.asarray(z0, dtype=float)
        w = np.asarray(problem.scale(z0[:-1]) if w is None else w, dtype=float)
        return self._newton(problem, z0, row, w)

    def tangent(self, problem, u: np.ndarray, lam: float, ref: np.ndarray,
                w: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Unit tangent at ``(u, lam)`` (weighted norm ``w``) oriented along ``ref``.

        Returns ``(tangent, sign of the determinant)``; raises
        :class:`~contband._core.errors.SingularJacobianError` at a singular point.
        """
        w = np.asarray(problem.scale(u) if w is None else w, dtype=float)
        return self._tangent(problem, u, lam, np.asarray(ref, dtype=float), w)

    def advance(self, problem, point: Point, ds: float,
                w: np.ndarray | None = None) -> tuple[Point | None, int]:
        """One predictor-corrector step of size ``ds`` from ``point``, ``(new or None, its)``.

        No events and no step control: e.g. the first step onto the branch found by a
        branch switch.
        """
        w = np.asarray(problem.scale(point.u) if w is None else w, dtype=float)
        return self._step_impl(problem, point, ds, w)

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
        rejected = 0  # failed tries since the last accepted point
        while True:
            self._crossed = None
            self._step_iterations = None
            new, it = self._step_impl(problem, point, ds, w)
            # the Newton iterations the step stands for (a chord corrector takes more)
            step_it = it if self._step_iterations is None else self._step_iterations
            boundary = False
            if new is None and self._crossed is not None:
                # the step would leave the domain: land on the bound instead
                bound = self._crossed
                new, it = self._land(problem, point, bound, ds, w)
                boundary = new is not None
                if not boundary:
                    self._crossed = bound
            check = (None if new is None or self.step_check is None
                     else self.step_check(problem, point, new))
            if new is None or _angle(point.tangent, new.tangent, w) > opts.max_angle or check:
                why = (f"Newton did not converge in {it} iterations" if new is None
                       else check or "the tangent turned too much")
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
                rejected += 1
                continue
            new.data["_rejected"] = rejected  # how hard the step was (stall monitors)
            rejected = 0
            if not boundary:
                new.s = point.s + ds
                new.ds = ds
            ds_used = new.ds
            stop = False
            found = self._found(problem, point, new, ds_used, values, w)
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
            ds = self._next_step(ds, step_it)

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


def _angle(t0: np.ndarray, t1: np.ndarray, w: np.ndarray) -> float:
    c = float(np.dot(t0 * w, t1 * w))
    return math.acos(max(-1.0, min(1.0, c)))
