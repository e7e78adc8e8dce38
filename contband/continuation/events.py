"""Events: scalar test functions along a branch, and the location of their changes.

An :class:`Event` marks a special point (a fold, a branch point, a parameter bound) by a
sign change (or, when discrete, any change) of its function between consecutive points.
:class:`EventLocation` is the part of a :class:`~contband.continuation._base.Continuer`
that finds the changes over a step and locates each one (Illinois secant, or bisection)
with the continuer's own trial steps; what it could not do is recorded, never dropped.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from contband._core.status import Status
from contband.continuation.branch import Point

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


class EventLocation:
    """Event detection and location over a step (a part of ``Continuer``).

    Uses the continuer's ``events``, ``locate_tol``, ``issues``, ``_locating`` and its trial
    steps (``_step_impl``).
    """

    def _found(self, problem, point: Point, new: Point, ds: float, values: dict,
               w) -> list:
        """``(s, event, located point)`` of each change of an event from ``point`` to ``new``.

        ``values`` holds each event's value at ``point`` (by ``id``) and is updated to
        ``new``'s; the located points are in the order of the arclength.
        """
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
                found += [(h.s, e, h) for h in self._located(problem, point, new, ds, e, v0,
                                                              v, w)]
            values[id(e)] = v
        found.sort(key=lambda f: f[0])
        return found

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
