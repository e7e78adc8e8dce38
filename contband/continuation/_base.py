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
from contband._core.linalg import Factorization, RowUpdate, bordered, factorize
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

    # -- shared linear algebra ------------------------------------------------------
    def _jac(self, problem: ContinuationProblem, u, lam):
        self.n_jacobian += 1
        return problem.jacobian(u, lam)

    def _factor(self, a, problem=None) -> Factorization:
        self.n_factorizations += 1
        # optional protocol members: blocks the factorization may eliminate on their own,
        # an ordering of the unknowns in which the Jacobian is banded, its levels
        return factorize(a, problem, overwrite=True)

    def _tangent(self, problem, u, lam, ref: np.ndarray, w: np.ndarray):
        """Unit tangent at ``(u, lam)`` oriented along ``ref``; also the det sign.

        Solves :math:`[J_u\\ J_\\lambda;\\ (W r)^T] t = [0; 1]` and normalises
        :math:`\\|t\\|_W = 1` (Allgower & Georg, ch. 2). The factorization is kept for the
        next corrector (:meth:`_reused`).
        """
        j_u, j_lam = self._jac(problem, u, lam)
        lu = self._factor(bordered(j_u, np.asarray(j_lam), ref * w * w), problem)
        rhs = np.zeros(problem.size + 1)
        rhs[-1] = 1.0
        raw = lu.solve(rhs)
        self._keep(problem, np.append(u, lam), lu, raw)
        t = raw / np.linalg.norm(raw * w)
        if np.dot(t * w, ref * w) < 0:
            t = -t
        return t, lu.det_sign

    # -- reused factorizations (chord steps) ---------------------------------------------
    #: Factorizations kept at recent points: the start of an event location and its last
    #: trial (each holds a factorization's memory).
    KEEP = 2

    def _keep(self, problem, z: np.ndarray, lu, t: np.ndarray) -> None:
        """Keep ``lu`` = factors of ``[J(z); r]`` and ``t = lu^{-1} e_{n+1}`` for chord steps."""
        if not self.newton.chord_for(problem.size):
            return
        self._kept = [k for k in self._kept if not (k[0] is problem and k[1] == z.tobytes())]
        self._kept.append((problem, z.tobytes(), z.copy(), lu, t))
        del self._kept[:-self.KEEP]

    def _reused(self, problem, point: Point, row: np.ndarray | None):
        """``(factorization of [J(point); row], point)`` from a kept one, or None.

        The kept factorization's bordering row is replaced by ``row`` (``None``: the fixed
        parameter, ``e_{n+1}``) without a new LU (:class:`~contband._core.linalg.RowUpdate`).
        Only for the trial steps of an event location: a step of the branch factorizes at
        its predictor, so that its first two corrections are Newton's and the step control
        sees the iterations full Newton would take (:func:`_newton_count`).
        """
        if not (self._locating and self.newton.chord_for(problem.size)):
            return None
        z = np.append(point.u, point.lam)
        key = z.tobytes()
        for k in self._kept:
            if k[0] is problem and k[1] == key:
                self._kept.remove(k)
                self._kept.append(k)  # most recently used last
                if row is None:
                    row = np.zeros(z.size)
                    row[-1] = 1.0
                try:
                    return RowUpdate(k[3], k[4], row), k[2]
                except SingularJacobianError:
                    return None
        return None

    def _newton(self, problem, z0: np.ndarray, row: np.ndarray | None, w: np.ndarray,
                chord=None):
        """Newton on :math:`R(z) = 0` plus the linear constraint ``row @ (z - z0) = 0``.

        With ``row = None`` the parameter is held fixed (natural corrector). ``chord`` is
        ``(factorization of [J; row] at z_c, z_c)`` from a nearby point to start from
        (:meth:`_reused`). With chord steps (:attr:`NewtonOptions.chord`) a factorization is
        reused while the corrections contract by ``max_contraction`` per iteration and computed
        again at the current iterate where they do not (Shamanskii); such a corrector ends
        with one Newton step from a fresh factorization, so its answer is as accurate as
        full Newton's. Returns ``(z, iterations)`` or ``(None, iterations)`` on failure.
        The last factorization of ``[J; row]`` is kept in ``self._last_lu``: one within
        the Newton tolerance of ``z`` (the tangent and the determinant sign are taken from
        it: one factorization per step of a chord corrector).
        """
        fixed = row is None
        if fixed:
            row = np.zeros(problem.size + 1)
            row[-1] = 1.0
        lo, hi = lam_bounds(problem)
        opts = self.newton
        self._step_iterations = None
        reuse = opts.chord_for(problem.size)
        lu = chord[0] if chord is not None and reuse else None
        inherited = lu is not None  # the factorization is the previous point's
        z = z0.copy()
        sizes: list[float] = []
        reused: list[bool] = []  # each applied correction: from a reused factorization
        it = growing = factorized = uses = 0
        pair, closing = "", False
        for _ in range(3 * opts.max_iter):  # solves, rejected chord corrections included
            if it >= opts.max_iter:
                break
            if not lo <= z[-1] <= hi:  # never evaluate outside the problem's domain
                self._crossed = lo if z[-1] < lo else hi
                return None, it + 1
            fresh = lu is None
            step = self._correction(problem, z, z0, row, fixed, lu)
            if step is None:
                return None, it + 1
            dz, lu = step
            size = float(np.linalg.norm(dz * w))
            if not np.isfinite(size):
                return None, it + 1
            tol = opts.tol * (1.0 + np.linalg.norm(z * w))
            if closing:
                # the closing Newton step. Larger than the tolerance, although the chord
                # iterate has converged (its error is below the last correction), it is
                # from a factorization next to a singular point (a branch point) and less
                # accurate than the chord iterate, which is kept (the fresh factors are
                # at it, for the tangent and the determinant sign)
                self._last_lu = lu
                return (self._apply(z, dz, z0, fixed) if size <= tol else z), it + 1
            theta = size / sizes[-1] if sizes and sizes[-1] > 0 else 0.0
            if not fresh and sizes:
                second = it == 1 and not inherited
                border = second and size > tol and _borderline(sizes[0], size, tol)
                if theta > REJECT or border:
                    # a reused factorization that contracts too slowly, or whose second
                    # correction cannot tell whether Newton's third is below tol (which
                    # decides whether the step grows): not applied; a Newton step from
                    # the same iterate instead
                    if inherited and not factorized and theta >= 1.0:
                        z, sizes, reused = z0.copy(), [], []  # the first one sent z off
                        it = 0
                    pair = "newton" if second else pair
                    lu = None
                    continue
                pair = pair or ("chord" if second else "")
            factorized += fresh
            uses = 1 if fresh else uses + 1  # corrections with the current factorization
            it += 1
            z = self._apply(z, dz, z0, fixed)
            sizes.append(size)
            reused.append(not fresh)
            if _converged(fresh, sizes, uses, tol, POLISH * tol):
                if not lo <= z[-1] <= hi:
                    self._crossed = lo if z[-1] < lo else hi
                    return None, it
                if reuse and not inherited:
                    # for the step control: the iterations full Newton would have taken
                    self._step_iterations = _newton_count(sizes, reused, pair, tol, it)
                if not fresh:
                    closing, lu = True, None
                    continue
                self._last_lu = lu
                return z, it
            if not reuse or _refresh(theta, fresh, size, POLISH * tol, opts, it):
                lu = None
            growing = growing + 1 if len(sizes) > 1 and size > sizes[-2] and fresh else 0
            if growing >= 3:
                return None, it
        return None, opts.max_iter

    def _correction(self, problem, z, z0, row, fixed: bool, lu):
        """``(dz, factorization)`` of one corrector iteration (factorized anew if no ``lu``).

        None where the residual is not finite or the matrix singular.
        """
        n = problem.size
        self.n_residual += 1
        if lu is None:  # the Jacobian first: a problem may keep the residual it computed
            j_u, j_lam = self._jac(problem, z[:n], z[-1])
        r = problem.residual(z[:n], z[-1])
        if not np.all(np.isfinite(r)):
            return None
        if lu is None:
            try:
                lu = self._factor(bordered(j_u, np.asarray(j_lam), row), problem)
            except SingularJacobianError:
                return None
        g = 0.0 if fixed else float(row @ (z - z0))
        return lu.solve(-np.append(r, g)), lu

    @staticmethod
    def _apply(z: np.ndarray, dz: np.ndarray, z0: np.ndarray, fixed: bool) -> np.ndarray:
        z = z + dz
        if fixed:
            z[-1] = z0[-1]  # exactly (the solve leaves rounding, e.g. -4e-34 at a bound)
        return z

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
                    found += [(h.s, e, h) for h in self._located(problem, point, new, ds_used,
                                                                  e, v0, v, w)]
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
            ds = self._next_step(ds, step_it)

    def _located(self, problem, point: Point, new: Point, ds: float, event: Event, v0: float,
                 v1: float, w) -> list[Point]:
        """The labelled points where ``event`` changes between ``point`` and ``new``.

        A discrete value can change more than once within a step (e.g. a fold, 1 -> 0
        unstable multipliers, and right after it a Neimark-Sacker point, 0 -> 2): after a
        located change whose value is not yet ``new``'s, the rest of the step is searched
        again. A change within 5 % of the step from the one located is not reported: the
        count settles there, next to a singular point (measured: 1 -> 0 -> 2 within 1.5 %
        of the step at a fold of two coupled Duffing oscillators). What could not be done
        is recorded in :attr:`issues`.
        """
        hits: list[Point] = []
        start, length, before = point, ds, v0
        for _ in range(8):
            self._locating = True  # trial steps start from the kept factorizations
            try:
                hit = self._locate(problem, start, length, event, before, w, v1)
            finally:
                self._locating = False
            if hit is None:
                self._issue("location_failed", event, new,
                            f"{event.label}: the sign change between s = {start.s:.6g} "
                            f"and {new.s:.6g} could not be located (no converged trial "
                            "point)")
                break
            if start is not point and hit.s - start.s <= 0.05 * ds:
                break  # the value settling next to the singular point just located
            if event.classify is not None:
                hit.label = event.classify(hit) or ""
            if hit.label:
                if not hit.data.get("location_converged", 1.0):
                    self._issue("location_not_converged", event, hit,
                                f"{hit.label} located only to "
                                f"{hit.data['location_error']:.2e} of the step "
                                f"(locate_tol = {self.locate_tol:g})")
                hits.append(hit)
            if not event.discrete:
                break
            after = self._event_value(event, hit)
            rest = new.s - hit.s
            if after is None or after == v1 or rest <= self.locate_tol * ds:
                break
            start, length, before = hit, rest, after
        return hits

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


#: A chord correction that contracts the previous one by more than this is not applied
#: (a Newton step from the same iterate instead); between ``max_contraction`` and it the
#: correction is applied and the next one computed anew.
REJECT = 0.5

#: A chord corrector converges to this fraction of the Newton tolerance before its closing
#: Newton step (measured: the folds' Floquet multiplier then sits at 1 to 1e-13, as with
#: full Newton, against 1.5e-10 when closing at the tolerance).
POLISH = 1e-2


def _newton_count(sizes: list[float], reused: list[bool], pair: str, tol: float,
                  it: int) -> int:
    """Iterations full Newton takes from the same predictor (for the step control).

    The first correction from the predictor's factorization is Newton's; the next one,
    from the same factorization at the first iterate, equals Newton's second to leading
    order (the factorization is one correction away): ``pair = "chord"``. So
    :math:`\\kappa_1 = d_2/d_1^2` estimates Newton's quadratic constant, the third
    correction gives a second estimate from the contraction,
    :math:`\\kappa_2 = (d_3/d_2)/(2d_1)` (the factorization is about :math:`d_1` from the
    solution), and Newton's corrections are modelled as :math:`d_{j+1} = \\kappa d_j^2`,
    :math:`\\kappa = \\sqrt{\\kappa_1\\kappa_2}`, until one is below ``tol``. Where the
    model cannot tell whether Newton's third correction is below ``tol`` (which decides
    whether the step grows, :func:`_borderline`), the corrector took Newton's second step
    (``pair = "newton"``): the counts up to 3 are measured, beyond them modelled from the
    second and third corrections. Without a pair: ``it``. ``reused`` tells which
    corrections came from a reused factorization.
    """
    if not pair or len(sizes) < 2:
        return min(it, len(sizes))
    if pair == "newton":
        for k in (2, 3):
            if len(sizes) >= k and sizes[k - 1] <= tol:
                return k
        if len(sizes) < 3:
            return it
        d, kappa, k = sizes[2], sizes[2] / sizes[1] ** 2, 3
    else:
        d, kappa, k = sizes[0], sizes[1] / sizes[0] ** 2, 1
        if len(sizes) > 2 and reused[2] and sizes[1] > 0 and sizes[2] < sizes[1]:
            kappa = math.sqrt(kappa * sizes[2] / sizes[1] / (2.0 * sizes[0]))
    while d > tol and k < 50:
        d = kappa * d * d
        k += 1
    return k


#: Half-width (a factor) of the window around ``tol`` in which the modelled third Newton
#: correction is not trusted (:func:`_borderline`). Measured over 319 steps of four branches
#: (studies/benchmarks/bench_newton.py model): with 30 the step control decides as with full
#: Newton in all of them (8: 6 differ) at Newton's second step taken in a third of them.
BORDERLINE = 30.0


def _borderline(d1: float, d2: float, tol: float) -> bool:
    """Whether Newton's third correction is too close to ``tol`` for the model.

    Modelled as :math:`d_2^3/d_1^2`, it is within a factor :data:`BORDERLINE` of ``tol``
    (the model's spread, :func:`_newton_count`).
    """
    d3 = d2**3 / d1**2 if d1 > 0 else 0.0
    return tol / BORDERLINE <= d3 <= BORDERLINE * tol


def _converged(fresh: bool, sizes: list[float], uses: int, tol: float, target: float) -> bool:
    """Whether the last correction ends the corrector.

    After a fresh factorization: below ``tol`` (Newton). A reused factorization converges
    linearly: it goes on to ``target`` (``POLISH * tol``, so that the closing Newton step,
    whose factors give the tangent and the sign of the determinant, is as close to the
    solution as full Newton's last one usually is; ``tol`` where it contracts slowly, next
    to a branch point), with a contraction of at most 1/2.
    """
    size = sizes[-1]
    if fresh:
        return size <= tol
    theta = size / sizes[-2] if len(sizes) > 1 and sizes[-2] > 0 else 0.0
    return size <= target and theta <= 0.5 or _contracted(sizes, uses, target)


def _contracted(sizes: list[float], uses: int, tol: float) -> bool:
    """A linearly converging corrector whose error left is below ``tol``.

    After three corrections with one factorization the contraction rate is estimated as
    the larger of the last two ratios; the error left after the last correction is about
    rate / (1 - rate) of it. Only a last correction within 10 ``tol`` is accepted so (one
    chord iteration saved, never more).
    """
    if uses < 3 or sizes[-1] > 10.0 * tol:
        return False
    rate = max(sizes[-1] / sizes[-2], sizes[-2] / sizes[-3])
    return rate <= 0.25 and sizes[-1] * rate / (1.0 - rate) <= tol


def _refresh(theta: float, fresh: bool, size: float, tol: float, opts, it: int) -> bool:
    """Whether to factorize again at the next iterate.

    After a Newton step that contracted by more than ``max_contraction`` (full Newton goes
    on), or a chord step at a rate that would not reach the tolerance within the iterations
    left (a chord correction that contracts too slowly is not even applied, see
    :meth:`Continuer._newton`).
    """
    if theta > opts.max_contraction or (theta >= 1.0 and not fresh):
        return True
    if theta <= 0.0:
        return False
    needed = math.log(tol / size) / math.log(theta)
    return it + needed > opts.max_iter


def lam_bounds(problem) -> tuple[float, float]:
    """The problem's optional ``lam_bounds`` (closed domain of the parameter), else the reals."""
    bounds = getattr(problem, "lam_bounds", None)
    return (-math.inf, math.inf) if bounds is None else (float(bounds[0]), float(bounds[1]))


def _angle(t0: np.ndarray, t1: np.ndarray, w: np.ndarray) -> float:
    c = float(np.dot(t0 * w, t1 * w))
    return math.acos(max(-1.0, min(1.0, c)))
