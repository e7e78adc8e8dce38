"""The tracer's rules, read off the branches and points it produces (docs/theory.md §5).

Each rule of the harmonic control leaves a trace in the recorded columns: a point is
flagged exactly when its estimate exceeds the tolerance with the harmonics it may use,
the count is lowered only after ``patience`` points far below the tolerance, and a point
with more harmonics is sought on the hyperplane through the point normal to the branch in
the continuation's weighted norm. A stability change is classified by the argument of
the critical multiplier: near pi a period doubling, complex a Neimark-Sacker point.
"""

import numpy as np
import pytest

import contband as cb
from contband.analyses.stability import Floquet
from contband.analyses.tracer import HarmonicControl, more_harmonics, stability_events
from contband.continuation.branch import Point
from contband.continuation.pseudo_arclength import PseudoArclength


def test_at_h_max_every_point_above_the_tolerance_is_flagged_and_only_those():
    tol = 1e-6
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), tol=tol, h_range=(4, 5))
    est, flags = b.column("error_estimate"), b.column("accuracy_flag")
    met = b.column("tolerance_met")
    # the error after a re-solve at H_max (NaN where there was none; none at all here when
    # the odd counts reach h_max = 5 at once)
    ver = np.array([p.data.get("verified_error", np.nan) for p in b.points])
    regular = np.isfinite(b.column("lam"))
    assert np.array_equal((flags == 1)[regular], (est > tol)[regular])
    assert np.array_equal(met == 0, flags == 1)
    # among them points that were never re-solved: the estimate alone decides
    assert np.any((flags == 1) & np.isnan(ver))


def test_harmonics_are_lowered_only_after_patience_points_below_low_tol():
    c = HarmonicControl()  # the default contract: low = 0.01, patience = 5
    b = cb.forced_response(cb.Duffing(c=0.05, k3=1.0, force=0.3), (0.5, 3.0),
                           harmonics="auto")
    h, est = b.column("harmonics"), b.column("error_estimate")
    lowered = np.flatnonzero(np.diff(h) < 0) + 1
    assert lowered.size >= 1  # the response comes down from its resonance: H falls
    for i in lowered:
        assert i >= c.patience
        assert np.all(est[i - c.patience:i] < c.low * c.tol), (i, est[i - c.patience:i])


def test_more_harmonics_are_sought_on_the_weighted_normal_hyperplane():
    # a backbone at omega ~ 10: the frequency's weight is 1/10 of the coefficients'
    b = cb.backbone(cb.Duffing(k=100.0, k3=50.0), (0.5, 3.0), harmonics=3, max_points=12)
    p = b.points[8]  # A = 2.4: H = 3 is far from converged
    problem = b.context["holder"]["by_size"][p.u.size]
    for cont in (None, PseudoArclength()):  # the one-step estimate and the re-solve
        new, z0, z = more_harmonics({}, problem, p, 7, cont)
        t = np.append(problem.convert(p.tangent[:-1], new), p.tangent[-1])
        w = np.asarray(new.scale(z0[:-1]), dtype=float)
        assert w.max() / w.min() >= 10  # the weights matter here
        step = (z - z0) * w
        assert np.linalg.norm(step) > 1e-4  # more harmonics move the point
        # orthogonal to the tangent in the W^2 inner product: measured 9e-14 relative
        # (in the plain product it is not: 0.65 ... 2.2)
        assert abs(np.dot(t * w, step)) <= 1e-11 * np.linalg.norm(t * w) * np.linalg.norm(step)


def _point_with_multiplier(angle: float, radius: float = 1.0 + 1e-3) -> Point:
    mu = np.array([radius * np.exp(1j * angle), radius * np.exp(-1j * angle), 0.3, 0.2])
    fl = Floquet(np.log(mu.astype(complex)), mu, np.array([], complex), 2, False)
    p = Point(np.zeros(3), 1.0, np.zeros(4))
    p.data["_floquet"] = fl
    return p


@pytest.mark.parametrize("angle, label", [(np.pi - 0.01, "PD"), (2.5, "NS"), (1.6, "NS"),
                                          (0.7, "NS"), (0.01, None)])
def test_a_stability_change_is_classified_by_the_critical_multiplier(angle, label):
    (event,) = stability_events({"problem": None})
    assert event.classify(_point_with_multiplier(angle)) == label
