"""The continuers on algebraic problems with known folds and branch points (no mechanics)."""

import numpy as np
import pytest

from contband import NaturalParameter, PseudoArclength, Status, StepOptions
from contband._core.errors import ParameterError
from contband.continuation._base import (
    branch_point_event,
    fold_event,
    parameter_bound_event,
)


class Circle:
    """u^2 + lam^2 = 1: folds at lam = +-1."""

    size = 1

    def residual(self, u, lam):
        return np.array([u[0] ** 2 + lam**2 - 1])

    def jacobian(self, u, lam):
        return np.array([[2 * u[0]]]), np.array([2 * lam])

    def scale(self, u):
        return np.ones(2)


class Pitchfork:
    """u (lam - u^2) = 0: trivial branch with a branch point at lam = 0."""

    size = 1

    def residual(self, u, lam):
        return np.array([u[0] * (lam - u[0] ** 2)])

    def jacobian(self, u, lam):
        return np.array([[lam - 3 * u[0] ** 2]]), np.array([u[0]])

    def scale(self, u):
        return np.ones(2)


def test_palc_passes_and_locates_folds():
    c = PseudoArclength(StepOptions(ds=0.1, ds_max=0.2, max_points=40))
    b = c.run(Circle(), np.array([1.0]), 0.0, 1.0)
    folds = b.special("LP")
    assert len(folds) >= 2
    for _, p in folds:
        assert abs(abs(p.lam) - 1.0) < 1e-12 and abs(p.u[0]) < 1e-14  # measured 0, 3.5e-17
    assert b.status is Status.MAX_POINTS
    assert c.n_factorizations > 0 and c.n_residual > 0


def test_palc_locates_branch_point_and_goes_on():
    c = PseudoArclength(StepOptions(ds=0.13, ds_max=0.2),
                        events=[fold_event(), branch_point_event(), parameter_bound_event(1.0)])
    b = c.run(Pitchfork(), np.array([0.0]), -1.0, 1.0)
    bps = b.special("BP")
    assert len(bps) == 1 and abs(bps[0][1].lam) < 1e-8
    assert b.success and b.points[-1].lam == pytest.approx(1.0, abs=1e-12)


def test_natural_parameter_stops_at_fold_with_a_status():
    c = NaturalParameter(StepOptions(ds=0.1, ds_min=1e-4, ds_max=0.2))
    b = c.run(Circle(), np.array([1.0]), 0.0, 1.0)
    assert b.status is Status.STEP_TOO_SMALL
    assert 0.99 < b.lam.max() < 1.0  # got close to the fold, kept every point
    assert len(b) > 5


def test_failed_start_is_a_status():
    class NoRoot(Circle):
        def residual(self, u, lam):
            return np.array([u[0] ** 2 + 1.0])

        def jacobian(self, u, lam):
            return np.array([[2 * u[0]]]), np.array([0.0])

    b = PseudoArclength().run(NoRoot(), np.array([1.0]), 0.0)
    assert b.status is Status.START_FAILED and not b.success


@pytest.mark.parametrize("kw", [dict(ds=-1), dict(ds=1.0, ds_max=0.5), dict(shrink=2.0)])
def test_bad_step_options(kw):
    with pytest.raises(ParameterError):
        StepOptions(**kw)


def test_interrupted_run_keeps_every_finished_point():
    import contband as cb

    seen = []

    def progress(i, point):
        seen.append(i)
        if len(seen) == 6:
            raise KeyboardInterrupt

    b = cb.backbone(cb.Duffing(), (0.01, 10.0), harmonics=5, progress=progress)
    assert b.status is Status.STOPPED_BY_USER and not b.success
    assert len(b) == 6 and all(np.isfinite(b.column("frequency")))


class Line:
    """u = lam: one regular branch, for event bookkeeping."""

    size = 1

    def residual(self, u, lam):
        return np.array([u[0] - lam])

    def jacobian(self, u, lam):
        return np.array([[1.0]]), np.array([-1.0])

    def scale(self, u):
        return np.ones(2)


def _run_line(event, ds=0.1):
    c = PseudoArclength(StepOptions(ds=ds, ds_max=ds, growth=1.0),
                        events=[event, parameter_bound_event(1.0)])
    return c.run(Line(), np.array([-1.0]), -1.0, 1.0)


def test_failed_event_evaluations_are_recorded():
    from contband.continuation._base import Event

    def f(p):
        if -0.45 < p.lam < -0.15:
            raise ValueError("no value here")
        return p.lam + 0.3  # crosses zero inside the failing stretch

    b = _run_line(Event("UZ", f))
    assert b.success
    kinds = {r["kind"] for r in b.issues}
    assert kinds == {"event_failed"}
    lams = [r["lam"] for r in b.issues]
    assert all(-0.45 < lam < -0.15 for lam in lams) and len(lams) >= 2
    assert "no value here" in b.issues[0]["detail"]
    assert not b.special("UZ")  # the sign change could not be tested: said, not hidden
    # a non-finite value is a failed evaluation too
    b = _run_line(Event("UZ", lambda p: np.nan if p.lam > 0.5 else p.lam - 0.7))
    assert b.issues and all(r["kind"] == "event_failed" for r in b.issues)


def test_location_that_fails_is_recorded_not_dropped():
    from contband.continuation._base import Event

    def f(p):
        if p.label:  # trial points of the location carry the event's label
            raise ArithmeticError("cannot evaluate while locating")
        return p.lam - 0.05

    b = _run_line(Event("UZ", f))
    assert b.success and not b.special("UZ")
    rec = [r for r in b.issues if r["kind"] == "location_failed"]
    assert len(rec) == 1 and 0.0 <= rec[0]["lam"] <= 0.2
    assert "could not be located" in rec[0]["detail"]


def test_location_that_stops_early_is_flagged():
    from contband.continuation._base import Event

    calls = []

    def f(p):
        if p.label:
            calls.append(p.lam)
            if len(calls) > 3:  # the corrector "fails" after three bisection trials
                raise ArithmeticError("singular")
        return p.lam - 0.0123

    b = _run_line(Event("UZ", f, continuous=False))
    (i, p), = b.special("UZ")
    assert p.data["location_converged"] == 0.0
    assert p.data["location_error"] == pytest.approx(2.0**-3, rel=1e-12)
    assert abs(p.lam - 0.0123) <= p.data["location_error"] * 0.1
    rec = [r for r in b.issues if r["kind"] == "location_not_converged"]
    assert len(rec) == 1 and "located only to 1.25e-01 of the step" in rec[0]["detail"]
    # a location that converged says so
    ok = _run_line(Event("UZ", lambda q: q.lam - 0.0123))
    (_, q), = ok.special("UZ")
    assert q.data["location_converged"] == 1.0 and not ok.issues
    assert q.lam == pytest.approx(0.0123, abs=1e-15)  # the secant is exact on a line


def test_branch_column_unknown_name_and_missing_entries():
    c = PseudoArclength(StepOptions(ds=0.1, ds_max=0.2, max_points=5))
    b = c.run(Circle(), np.array([1.0]), 0.0, 1.0)
    b.points[1].data["x"] = 2.0
    col = b.column("x")
    assert col[1] == 2.0 and np.isnan(col[0])  # missing on some points: NaN there
    with pytest.raises(ParameterError, match="no column 'amplitud'"):
        b.column("amplitud")
    assert b.column("iterations").dtype.kind == "i"
    assert type(b)().column("anything").size == 0  # an empty branch has no columns


def test_cli_summary_shows_the_issues():
    from contband.cli._common import summary as _summary
    from contband.continuation._base import Event

    def f(p):
        if p.label:
            raise ArithmeticError("x")
        return p.lam - 0.05

    text = _summary(_run_line(Event("UZ", f)), 0.0)
    assert "warning: UZ: the sign change between" in text
