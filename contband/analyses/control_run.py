"""The harmonic control along one :func:`~contband.analyses.tracer.trace` run.

Each recorded point is assessed against the tolerance (its error estimate computed, or
extrapolated far below the tolerance); at each point the control decides to raise
:math:`H` (re-converging the point), verify it by a re-solve with more harmonics, or
lower it, and at the end of the run it summarises the accuracy of the branch. Its
state is a row of floats stored with every point, so that a resumed run continues
exactly (:meth:`ControlRun.snapshot`).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from contband.analyses.error_estimate import (
    estimate_error,
    more_harmonics,
    point_epsilon2,
    relative_changes,
)
from contband.analyses.harmonic_control import (
    ACCURACY_FLAGS,
    DEFAULT_TOL,
    HarmonicControl,
    odd_only,
)
from contband.analyses.limits import Monitor
from contband.continuation._base import Continuer
from contband.continuation.branch import Branch, Point

log = logging.getLogger("contband")


class ControlRun:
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
            # within a factor 1.6 of the converged change (harmonic_control)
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
        t, det = self.cont.tangent(new, z[:n], z[-1], t_old, w)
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
