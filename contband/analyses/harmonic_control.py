"""The harmonic control's settings: an accuracy-controlled or a fixed harmonic count.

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
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from contband._core import checks
from contband._core.errors import ParameterError
from contband.continuation.branch import Point
from contband.continuation.options import MAX_POINTS
from contband.discretizations.harmonic_balance import MAX_HARMONICS as MAX_HARMONICS

#: Default tolerance of the accuracy contract: relative error of frequency, amplitude and
#: Fourier coefficients.
DEFAULT_TOL = 1e-4
#: The range of the accuracy tolerances ``tol`` and ``eps2`` (of every analysis, of
#: :class:`HarmonicControl` and of ``--tol``, ``--eps2``): relative errors above round-off
#: (below 1e-13 the error estimate, a difference of two solutions, is round-off itself and
#: the tolerance cannot be met) and at most 0.5 (1 or more is no accuracy at all).
TOL_RANGE = (1e-13, 0.5)


def check_tolerance(name: str, value) -> float:
    """An accuracy tolerance in :data:`TOL_RANGE`, else one line naming ``name``.

    ``tol must be a relative tolerance >= 1e-13 and <= 0.5, got 2`` (as ``--tol`` says).
    """
    lo, hi = TOL_RANGE
    what = f"{name} must be a relative tolerance >= {lo:g} and <= {hi:g}"
    try:
        v = checks.number(name, value)
    except ParameterError:
        raise ParameterError(f"{what}, got {checks.show(value)}") from None
    if not lo <= v <= hi:
        raise ParameterError(f"{what}, got {checks.show(value)}")
    return v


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
        Every count is an integer from 1 to
        :data:`MAX_HARMONICS` (512).
    tol
        Tolerance of the accuracy contract (``criterion="error"``: the relative error of
        frequency, amplitude and Fourier coefficients, see the module docstring) or of
        :math:`\\varepsilon_2` (``criterion="eps2"``), in :data:`TOL_RANGE`. ``None``: no
        tolerance (a fixed count that only reports its error estimate).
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

    ``patience`` and ``verify_every`` are integers from 0, ``report_every`` from 1, all at
    most :data:`~contband.continuation.options.MAX_POINTS` (the points of a branch).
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
            object.__setattr__(self, name, checks.integer(name, getattr(self, name), 1,
                                                          MAX_HARMONICS))
        object.__setattr__(self, "criterion", checks.text(
            "criterion", self.criterion, choices=("error", "eps2")))
        if self.tol is not None:
            object.__setattr__(self, "tol", check_tolerance(
                "eps2" if self.criterion == "eps2" else "tol", self.tol))
        object.__setattr__(self, "low", checks.number("low", self.low))
        for name in ("patience", "verify_every", "report_every"):
            object.__setattr__(self, name, checks.integer(
                name, getattr(self, name), 1 if name == "report_every" else 0, MAX_POINTS))
        if not 1 <= self.h_min <= self.h_start <= self.h_max:
            raise ParameterError(
                f"harmonics must satisfy 1 <= h_min <= h_start <= h_max, got "
                f"{self.h_min}, {self.h_start}, {self.h_max}")
        if self.criterion not in ("error", "eps2"):
            raise ParameterError(f"criterion must be 'error' or 'eps2', got {self.criterion!r}")
        if self.tol is None and self.adaptive:
            raise ParameterError("an adaptive harmonic count needs a tolerance tol")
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
        n = checks.integer("harmonics", n_harmonics, 1, MAX_HARMONICS)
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

    def unused_settings(self) -> list[str]:
        """One line for each setting given (not its default) that this control never uses.

        ``low``, ``patience`` and ``verify_every`` decide when an adaptive count is lowered
        or verified: a fixed count (``h_min == h_max``) has no such decision.
        ``verify_every`` re-solves under the accuracy contract only (``criterion="error"``).
        (``report_every`` always has an effect: it says where the estimate is computed
        rather than extrapolated.) The analyses refuse these at their boundary
        (:func:`~contband.analyses._common.refuse_unused_harmonic_options`); internal
        controls derived from a user's (a period-doubled branch) may fix the count.
        """
        given = [f.name for f in fields(self)
                 if f.name in ("low", "patience", "verify_every")
                 and getattr(self, f.name) != f.default]
        if not self.adaptive:
            return [f"{name} applies only to an adaptive count (h_min < h_max); got h_min = "
                    f"h_max = {self.h_max}" for name in given]
        if self.criterion != "error" and "verify_every" in given:
            return [f"verify_every applies only to criterion='error' (the accuracy contract); "
                    f"got criterion={self.criterion!r}"]
        return []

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
