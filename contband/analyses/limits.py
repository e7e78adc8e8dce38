"""When a branch ends before its range: budgets, stalls and internal resonances.

The tracer asks a :class:`Monitor` after every recorded point whether the branch should
end there, and with which :class:`~contband._core.status.Status` and one-line reason
(``branch.settings["reason"]``, shown in ``branch.message``):

* ``MAX_SECONDS``: the run has used its time budget ``max_seconds``;
* ``MAX_HARMONICS``: the error estimate exceeds the tolerance with ``h_max`` harmonics
  (the harmonic budget) -- continuing would only add points that miss the contract;
* ``INTERNAL_RESONANCE`` (``resonance="end"``, the backbones' default): the point is a
  fold of the continuation parameter caused by an internal resonance
  (:func:`~contband.analyses.resonance.diagnose` names harmonic and mode). On a backbone
  (parameter :math:`\\ln a`) such a fold turns the branch back in amplitude onto the
  other mode; the range cannot be covered along it;
* ``INTERNAL_RESONANCE`` also where the mesh cannot represent the resonance (the mode, or
  the harmonic's shape, is at the grid scale: ``Resonance.unresolved``), whatever
  ``resonance`` says, under the accuracy contract (an adaptive harmonic count: no count
  of harmonics converges a branch the mesh does not resolve; a fixed count is traced as
  asked, e.g. [KL09]'s H = 8 families of the band at V = 1.4, which pass such branch
  points):

  - *takeover*: the harmonic that drives the unresolved mode carries more of the motion
    than the first (:data:`TAKEOVER_SHARE`): the branch has become a vibration of a mode
    of the mesh (the string at V = 0.8 on 12 elements followed beyond its fold; on 24
    and 48 elements the backbone has no fold there);
  - *cluster*: branch points every few steps (:data:`CLUSTER_BPS` within
    :data:`CLUSTER_WINDOW` points) with the same unresolved harmonic, at least
    :data:`CLUSTER_SHARE` of the first, at each of them and at the point (the band in
    air at V = 1.4 below the rotating wave's amplitude on 12 elements, where the 3rd
    harmonic's shape is at the grid scale and the branch meets a branch point every
    few steps: more harmonics cannot resolve a mesh);

  the reason names the finer mesh to try (``n_elements=24``, CLI ``--set
  n_elements=24``) and the branch points passed;
* ``STALLED``: the steps have stayed far below the initial one for many points, or
  have been cut that far by a corrector failing at nearly every step (the Jacobian is
  nearly singular along the branch, e.g. where a resonant harmonic is no longer phase
  locked): instead of crawling to ``ds_min``, the branch ends with what drives it.

Each reason says how to go on (raise the budget, follow the resonance, switch at a
branch point).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from contband._core.checks import integer, number
from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.analyses.harmonic_control import MAX_HARMONICS as MAX_HARMONICS  # its old home
from contband.analyses.resonance import Resonance, diagnose, harmonic_shares
from contband.continuation.options import MAX_POINTS

#: Largest time budget ``max_seconds`` (about 116 days; a run is meant to end earlier).
MAX_SECONDS = 1e7

log = logging.getLogger("contband")

#: Points over which the corrector's failures are counted (:attr:`Limits.stall_failures`).
FAILURE_WINDOW = 10
#: A harmonic driving an unresolved mode with more than this share of the first
#: harmonic (DOF-scaled norms) has taken the branch over from the branch's own mode.
TAKEOVER_SHARE = 1.0
#: Points over which branch points are counted (the cluster rule) ...
CLUSTER_WINDOW = 20
#: ... the branch points among them that make a cluster of resonances ...
CLUSTER_BPS = 3
#: ... where the unresolved harmonic has at least this share of the first.
CLUSTER_SHARE = 1e-2
#: Small steps in a row before the failure rule ends a branch: a sharp fold is passed
#: with a few rejected, small steps (the supercritical band in air at V = 1.4 turns back
#: at A/L = 0.0167 so) and recovers; a stalled corrector keeps its steps small.
STALL_CONFIRM = 3


@dataclass(frozen=True)
class Limits:
    """Budgets and end rules of one traced branch.

    Attributes
    ----------
    max_seconds
        Time budget of the branch (None: none), > 0 and at most :data:`MAX_SECONDS`.
    resonance
        ``"end"``: end at a fold of the parameter caused by an internal resonance;
        ``"follow"``: follow the branch through it with the harmonics it needs.
    mode
        The branch's linear mode (names the other mode of a resonance), or None.
    stall_points, stall_step
        End when ``stall_points`` consecutive regular points were reached with steps
        below ``stall_step`` times the largest step of the branch so far (at least the
        initial step). ``stall_points`` is an integer from 1 to
        :data:`~contband.continuation.options.MAX_POINTS`, ``stall_step`` in (0, 1).
    stall_failures
        Also end at a regular point with a step below ``stall_step`` times the largest
        when the corrector failed (a rejected step) at least ``stall_failures`` times over
        the last :data:`FAILURE_WINDOW` points and :data:`STALL_CONFIRM` steps in a row were
        small: the step is small because Newton fails,
        not because the branch needs it (a regular branch recovers its step after a few
        rejections). An integer from 1 to :data:`FAILURE_WINDOW` (more could never be
        counted).
    """

    max_seconds: float | None = None
    resonance: str = "follow"
    mode: int | None = None
    stall_points: int = 15
    stall_step: float = 1e-2
    stall_failures: int = 8

    def __post_init__(self) -> None:
        if self.max_seconds is not None:
            number("max_seconds", self.max_seconds, positive=True, hi=MAX_SECONDS)
        if self.resonance not in ("end", "follow"):
            raise ParameterError(f"resonance must be 'end' or 'follow', got {self.resonance!r}")
        integer("stall_points", self.stall_points, 1, MAX_POINTS)
        integer("stall_failures", self.stall_failures, 1, FAILURE_WINDOW)
        if not 0 < number("stall_step", self.stall_step) < 1:
            raise ParameterError(f"stall_step must satisfy 0 < stall_step < 1, got "
                                 f"{self.stall_step}")


def check_budgets(max_seconds, h_max, h_range) -> tuple[float | None, tuple[int, int]]:
    """Validate ``max_seconds`` and ``h_max``; ``h_range`` with ``h_max`` as its upper end."""
    if max_seconds is not None:
        max_seconds = number("max_seconds", max_seconds, positive=True, hi=MAX_SECONDS)
    if h_max is not None:
        h_max = integer("h_max", h_max, 1, MAX_HARMONICS)
        try:
            lo = int(h_range[0])
        except (TypeError, ValueError, IndexError):
            lo = 1
        if h_max < lo:
            raise ParameterError(f"h_max must be >= h_min = {lo} (h_range), got {h_max}")
        h_range = (h_range[0], h_max)
    return max_seconds, h_range


class Monitor:
    """Decides, point by point, whether a branch ends early (see the module docstring)."""

    def __init__(self, limits: Limits, control, step_ds: float, holder: dict) -> None:
        self.limits, self.control, self.holder = limits, control, holder
        self.small_steps = 0
        self.largest = step_ds  # the largest step so far (the initial one at first)
        self.failures: list[int] = []  # rejected steps before each of the last points
        # the last points: (point, problem) of a branch point, None for another point
        self.window: list = []
        self.go_on: list[str] = []  # CLI options that go on past the end (set with it)
        self.rule = ""  # which rule of the mesh ended the branch: "cluster" or "takeover"

    def diagnose(self, problem, point) -> Resonance | None:
        """The resonance diagnosis at ``point`` (cached in ``point.data``)."""
        if "_resonance" not in point.data and np.isfinite(point.lam):
            x, omega, _ = problem.state(point.u, point.lam)
            hb = problem.hb_at(point.lam)
            point.data["_resonance"] = diagnose(hb.system, hb.coefficients(x), omega,
                                                self.limits.mode,
                                                self.holder.setdefault("modes", {}))
        return point.data.get("_resonance")

    def check(self, point, problem, branch) -> tuple[Status, str] | None:
        """``(status, reason)`` when the branch should end at ``point``, else None."""
        lim, c, d = self.limits, self.control, point.data
        if lim.max_seconds is not None and d.get("elapsed", 0.0) > lim.max_seconds:
            return Status.MAX_SECONDS, (f"{d['elapsed']:.1f} s > max_seconds = "
                                        f"{lim.max_seconds:g} at {_where(point)}")
        h = int(d.get("harmonics", 0))
        if (c.adaptive and c.checked and d.get("accuracy_flag") == 1
                and c.raised(h, d.get("_odd", False)) <= h):  # no count left below h_max
            value = d.get("error_estimate" if c.criterion == "error" else "epsilon2", math.nan)
            res = self.diagnose(problem, point)
            why = _budget_why(res, branch, _symbol(problem))
            return Status.MAX_HARMONICS, (
                f"{'error estimate' if c.criterion == 'error' else 'eps2'} {value:.2e} > "
                f"{c.tol:g} with h_max = {c.h_max} harmonics at {_where(point)}{why}; raise "
                f"h_max (e.g. h_max={_more(c.h_max)}, CLI --h-max {_more(c.h_max)}) or the "
                "tolerance")
        if lim.resonance == "end" and point.label == "LP":
            res = self.diagnose(problem, point)
            if res is not None and res.internal:
                self._refine(res)
                return Status.INTERNAL_RESONANCE, _resonance_reason(point, problem, res,
                                                                    branch)
        unresolved = self._unresolved(point, problem, branch)
        if unresolved is not None:
            return unresolved
        self.failures = (self.failures + [int(d.get("_rejected", 0))])[-FAILURE_WINDOW:]
        if not point.label and point.ds > 0.0:
            threshold = lim.stall_step * self.largest
            self.largest = max(self.largest, point.ds)
            self.small_steps = self.small_steps + 1 if point.ds < threshold else 0
            failed = sum(self.failures)
            if self.small_steps >= lim.stall_points:
                what = (f"{self.small_steps} steps in a row below {threshold:.2g} "
                        f"({lim.stall_step:g} of the largest step)")
            elif self.small_steps >= STALL_CONFIRM and failed >= lim.stall_failures:
                what = (f"the corrector failed {failed} times over the last "
                        f"{len(self.failures)} points and the step is down to "
                        f"{point.ds:.2g} (below {lim.stall_step:g} of the largest step)")
            else:
                return None
            res = self.diagnose(problem, point)
            why = ""
            if res is not None and (res.internal or res.unresolved):
                why = f"; {res.describe(_symbol(problem))}"
                self._refine(res)
                if lim.resonance == "follow" and not res.unresolved:
                    why += ("; resonance='end' (CLI --resonance end) ends the branch at the "
                            "fold of the resonance instead")
            return Status.STALLED, f"{what} at {_where(point)}{why}{_switch_hint(branch)}"
        return None

    def _refine(self, res: Resonance) -> None:
        """Go on with the finer mesh where ``res`` is a resonance of the mesh."""
        if res.unresolved and res.refine:
            self.go_on = ["--set", res.refine]

    def _unresolved(self, point, problem, branch) -> tuple[Status, str] | None:
        """The cluster and takeover rules (module docstring), or None."""
        if not (self.control.adaptive and self.control.checked and np.isfinite(point.lam)):
            return None  # a fixed harmonic count promises no convergence: traced as asked
        self.window = (self.window + [(point, problem) if point.label == "BP" else None]
                       )[-CLUSTER_WINDOW:]
        if point.label:
            return None
        bps = [w for w in self.window if w is not None]
        if len(bps) >= CLUSTER_BPS:
            res = self.diagnose(problem, point)
            if _in_cluster(res, res) and all(_in_cluster(self.diagnose(q, p), res)
                                             for p, q in bps):
                what = (f"{len(bps)} branch points in the last {len(self.window)} points, "
                        f"each with harmonic {res.harmonic} unresolved (here "
                        f"{100 * res.share:.3g} % of the first): a cluster of resonances "
                        "with modes of the mesh, no converged branch on it")
                self._refine(res)
                self.rule = "cluster"
                return Status.INTERNAL_RESONANCE, _mesh_reason(what, point, problem, res,
                                                               branch)
        shares = harmonic_shares_at(problem, point)
        if shares is None or not np.nanmax(shares[2:], initial=0.0) > TAKEOVER_SHARE:
            return None
        res = self.diagnose(problem, point)
        if res is None or not (res.internal and res.unresolved
                               and res.share > TAKEOVER_SHARE):
            return None
        what = (f"harmonic {res.harmonic} carries {res.share:.3g} times the first harmonic: "
                f"mode {res.mode} of the mesh has taken the branch over from mode "
                f"{res.own_mode}")
        self._refine(res)
        self.rule = "takeover"
        return Status.INTERNAL_RESONANCE, _mesh_reason(what, point, problem, res, branch)


def harmonic_shares_at(problem, point):
    """:func:`~contband.analyses.resonance.harmonic_shares` at ``point`` (None: 1 harmonic)."""
    x = problem.state(point.u, point.lam)[0]
    hb = problem.hb_at(point.lam)
    shares = harmonic_shares(hb.coefficients(x), hb.system.dof_scale())
    return shares if shares.size >= 3 else None


def _in_cluster(res: Resonance | None, like: Resonance | None) -> bool:
    """An unresolved harmonic of at least :data:`CLUSTER_SHARE`, the same as ``like``'s."""
    return (res is not None and like is not None and res.harmonic == like.harmonic
            and res.unresolved and res.share >= CLUSTER_SHARE)


def _mesh_reason(what: str, point, problem, res: Resonance, branch) -> str:
    """The one-line reason of an end at an unresolved resonance."""
    sym = _symbol(problem)
    log.info("unresolved resonance at %s: %s", _where(point), res.describe(sym))
    drive = f"; {res.describe(sym, mesh=False)}" if res.internal else ""
    return (f"{what} at {_where(point)}{drive}; {res.mesh_text()}: {res.advice()}"
            f"{_switch_hint(branch)}")


def _budget_why(res: Resonance | None, branch, symbol: str) -> str:
    """What needs the harmonics at a ``MAX_HARMONICS`` end.

    The point's resonance, else the last one named when H was raised
    (``settings["resonances"]``), or ``""``.
    """
    if res is not None and (res.internal or res.unresolved):
        return f"; {res.describe(symbol)}"
    seen = branch.settings.get("resonances") if branch is not None else None
    if not seen:
        return ""
    r = seen[-1]
    return (f"; H was last raised for harmonic {r['harmonic']} driving mode {r['mode']} "
            f"(point {r['index']})")


def _more(h: int) -> int:
    return h + max(8, h // 2)


def _symbol(problem) -> str:
    return "F" if problem.hb.system.frequency_scale() != 1.0 else "w"


def _where(point) -> str:
    d = point.data
    return f"A = {d.get('amplitude', math.nan):.6g}, F = {d.get('F', math.nan):.6g}"


def _switch_hint(branch) -> str:
    bps = [p for p in branch.points if p.label == "BP"]
    if not bps:
        return ""
    return (f"; {len(bps)} branch point(s) on the way (first at {_where(bps[0])}): "
            "switch_branch(branch, index) follows the other branch (CLI --switch-at BP1)")


def _resonance_reason(point, problem, res: Resonance, branch) -> str:
    """The one-line reason of an ``INTERNAL_RESONANCE`` end."""
    log.info("fold of an internal resonance at %s: %s", _where(point),
             res.describe(_symbol(problem)))
    follow = ("resonance='follow' (CLI --resonance follow) follows the branch beyond the "
              "fold on this mesh" if res.unresolved else "to follow the branch beyond the "
              "fold: resonance='follow' (CLI --resonance follow)")
    return (f"fold LP at {_where(point)}, {res.describe(_symbol(problem))}; {follow}"
            f"{_switch_hint(branch)}")
