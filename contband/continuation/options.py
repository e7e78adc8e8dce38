"""Frozen option sets of the continuers, validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from contband._core.checks import integer, number
from contband._core.errors import ParameterError


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ParameterError(message)


#: Fewest unknowns for which chord steps are the default: below, a factorization costs no
#: more than the residual and the solve a chord iteration adds (measured: the same time at
#: 60-110 unknowns, 13 % more for Duffing's 15; 1.3-1.4 times less from 220 on,
#: studies/benchmarks/bench_newton.py).
CHORD_MIN_SIZE = 100
#: Most Newton iterations of one corrector (``NewtonOptions.max_iter``).
MAX_ITER = 1000
#: Most points of one branch (``StepOptions.max_points``, the analyses' ``max_points``).
MAX_POINTS = 10_000_000


@dataclass(frozen=True)
class NewtonOptions:
    """Settings of the Newton corrector.

    Attributes
    ----------
    tol
        Converged when the weighted step norm is below ``tol`` (relative to the
        weighted norm of the state, plus one).
    max_iter
        Iterations before the corrector gives up (then the step is halved); an integer
        from 1 to :data:`MAX_ITER` (1000).
    chord
        Reuse factorizations (chord/Shamanskii steps): a step keeps the factorization of
        its predictor while the corrections contract by ``max_contraction`` per iteration
        and closes with one Newton step, whose factors give the tangent and the sign of
        the determinant (so the points are as accurate as full Newton's); the trial steps
        of an event location start from the factorization kept at the step's first point.
        ``None`` (default): for problems of at least :data:`CHORD_MIN_SIZE` unknowns;
        ``False``: full Newton (a factorization per iteration).
    max_contraction
        Largest ratio of successive corrections accepted from a reused factorization.

    A corrector whose step norm grows three iterations in a row is stopped early
    (divergence), and the step is halved.
    """

    tol: float = 1e-10
    max_iter: int = 12
    chord: bool | None = None
    max_contraction: float = 0.3

    def chord_for(self, size: int) -> bool:
        """Whether a problem of ``size`` unknowns takes chord steps."""
        return size >= CHORD_MIN_SIZE if self.chord is None else self.chord

    def __post_init__(self) -> None:
        object.__setattr__(self, "tol", number("newton tol", self.tol, positive=True))
        object.__setattr__(self, "max_iter", integer("newton max_iter", self.max_iter, 1,
                                                             MAX_ITER))
        _require(0 < self.tol < 1, f"newton tol must satisfy 0 < tol < 1, got {self.tol}")
        _require(self.chord is None or isinstance(self.chord, bool),
                 f"newton chord must be None, True or False, got {self.chord!r}")
        object.__setattr__(self, "max_contraction",
                           number("newton max_contraction", self.max_contraction))
        _require(0 < self.max_contraction < 1, "newton max_contraction must satisfy "
                 f"0 < max_contraction < 1, got {self.max_contraction}")


@dataclass(frozen=True)
class StepOptions:
    """Arclength step control; give only the settings you want to change.

    Every field left at ``None`` takes the value of the analysis' defaults (documented
    with each analysis, e.g. :data:`contband.analyses._common.DEFAULTS`) or, for a
    continuer used on its own, of :data:`GENERIC_STEP`. So ``StepOptions(ds_max=0.02)``
    keeps the analysis' other settings; a default step ``ds`` that the new bounds exclude
    is moved inside them (:meth:`merged`). Values you give are never changed.

    Attributes
    ----------
    ds
        Initial step (in the weighted norm of the problem's ``scale``).
    ds_min, ds_max
        Bounds of the step. Below ``ds_min`` the branch ends.
    max_points
        Maximum number of accepted points, from 1 to :data:`MAX_POINTS` (10 000 000).
    target_iterations
        Newton iterations per step aimed at: fewer grow the step, more shrink it; from 1
        to :data:`MAX_ITER` (1000).
    growth, shrink
        Factors for growing (when converged in fewer iterations than the target)
        and shrinking (after a failure) the step.
    max_angle
        Largest angle (radians) between consecutive tangents before a step is
        rejected and retried with half the step.
    """

    ds: float | None = None
    ds_min: float | None = None
    ds_max: float | None = None
    max_points: int | None = None
    target_iterations: int | None = None
    growth: float | None = None
    shrink: float | None = None
    max_angle: float | None = None

    def __post_init__(self) -> None:
        for k in _FIELDS:  # numbers (or None: the analysis' default), checked for type
            x = getattr(self, k)
            if x is not None:
                object.__setattr__(self, k, integer(k, x, 1, _INTEGER_FIELDS[k])
                                   if k in _INTEGER_FIELDS else number(k, x))
        v = {k: getattr(self, k) for k in _FIELDS if getattr(self, k) is not None}
        for name in ("ds", "ds_min", "ds_max"):
            if name in v:
                _require(v[name] > 0 and math.isfinite(v[name]),
                         f"{name} must be > 0, got {v[name]}")
        lo, mid, hi = v.get("ds_min"), v.get("ds"), v.get("ds_max")
        given = [x for x in (lo, mid, hi) if x is not None]
        _require(given == sorted(given),
                 "steps must satisfy 0 < ds_min <= ds <= ds_max, got "
                 f"{_show(lo)}, {_show(mid)}, {_show(hi)}")
        if "max_points" in v:
            _require(int(v["max_points"]) == v["max_points"] and v["max_points"] >= 1,
                     f"max_points must be an integer >= 1, got {v['max_points']}")
        if "target_iterations" in v:
            _require(v["target_iterations"] >= 1,
                     f"target_iterations must be >= 1, got {v['target_iterations']}")
        if "growth" in v:
            _require(v["growth"] >= 1, f"growth must be >= 1, got {v['growth']}")
        if "shrink" in v:
            _require(0 < v["shrink"] < 1,
                     f"shrink must satisfy 0 < shrink < 1, got {v['shrink']}")
        if "max_angle" in v:
            _require(0 < v["max_angle"] <= math.pi,
                     f"max_angle must satisfy 0 < max_angle <= pi, got {v['max_angle']}")

    @property
    def complete(self) -> bool:
        """True when every setting is given."""
        return all(getattr(self, k) is not None for k in _FIELDS)

    def merged(self, defaults: StepOptions | None = None) -> StepOptions:
        """Every unset field from ``defaults`` (then :data:`GENERIC_STEP`); a complete copy.

        Defaults are adjusted to the given values where they would conflict: a default
        ``ds`` outside given bounds is clipped into them, and default bounds are widened
        to contain a given ``ds`` or the other given bound.
        """
        base = {k: getattr(GENERIC_STEP, k) for k in _FIELDS}
        if defaults is not None:
            base.update({k: getattr(defaults, k) for k in _FIELDS
                         if getattr(defaults, k) is not None})
        mine = {k: getattr(self, k) for k in _FIELDS if getattr(self, k) is not None}
        out = {**base, **mine}
        lo, ds, hi = out["ds_min"], out["ds"], out["ds_max"]
        if "ds_min" not in mine:
            lo = min(lo, ds if "ds" in mine else hi)
        if "ds_max" not in mine:
            hi = max(hi, ds if "ds" in mine else lo)
        if "ds" not in mine:
            ds = min(max(ds, lo), hi)
        out.update(ds_min=lo, ds=ds, ds_max=hi)
        return StepOptions(**out)


_FIELDS = tuple(f.name for f in fields(StepOptions))
#: The integer fields and their largest values.
_INTEGER_FIELDS = {"max_points": MAX_POINTS, "target_iterations": MAX_ITER}


def _show(x) -> str:
    return "(default)" if x is None else f"{x}"


#: Settings of a continuer used without an analysis (analyses have their own defaults).
GENERIC_STEP = StepOptions(ds=0.05, ds_min=1e-6, ds_max=0.5, max_points=500,
                           target_iterations=4, growth=1.6, shrink=0.5, max_angle=0.5)
