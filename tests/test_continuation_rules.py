"""The continuers' definitions, read off the branches they produce (docs/theory.md §7).

Pseudo-arclength: the predictor ``z_i + ds t_i`` and a corrector on the hyperplane through
it orthogonal to ``t_i`` in the weighted inner product ``W^2``; the arclength grows by the
step. Natural parameter: the parameter steps by ``ds / w_lambda``. The step grows after an
easy corrector and shrinks after a hard one, within its bounds. Newton stops on the
weighted step, so a model of tiny amplitudes converges as fully as one of order one.
"""

import numpy as np
import pytest

import contband as cb
from contband.analyses.problems import ForcedResponse
from contband.continuation.natural import NaturalParameter
from contband.continuation.options import StepOptions
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance


def _regular_pairs(branch):
    """Consecutive regular points (no located point, no change of H) after the first."""
    pts = branch.points
    for a, b in zip(pts[1:-1], pts[2:]):
        if not a.label and not b.label and a.u.size == b.u.size and np.isfinite(a.lam):
            yield a, b


@pytest.fixture(scope="module")
def backbone():
    # omega ~ 10: the frequency is weighted by 1/10, the coefficients by 1
    return cb.backbone(cb.Duffing(k=100.0, k3=50.0), (0.05, 3.0), harmonics=5)


def test_the_corrector_lies_on_the_weighted_normal_hyperplane_of_the_predictor(backbone):
    problem = backbone.context["holder"]["problem"]
    n = 0
    for a, b in _regular_pairs(backbone):
        w = np.asarray(problem.scale(a.u), dtype=float)
        za, zb = np.append(a.u, a.lam), np.append(b.u, b.lam)
        off = (zb - (za + b.ds * a.tangent)) * w  # corrector move from the predictor
        size = np.linalg.norm(zb * w)
        assert np.linalg.norm(off) > 1e-6 * size  # the corrector did move (1e-5 ... 1e-2)
        # rounding of z: measured <= 6.4e-17 of |z|; in the plain inner product the move
        # is far from orthogonal (0.01 ... 7.6 relative)
        assert abs(np.dot(a.tangent * w, off)) <= 6e-15 * size
        n += 1
    assert n >= 10


def test_the_arclength_grows_by_the_step(backbone):
    s, ds = backbone.column("s"), backbone.column("ds")
    labels = [p.label for p in backbone.points]
    for i in range(2, len(s)):
        if not labels[i] and not labels[i - 1]:
            assert s[i] - s[i - 1] == pytest.approx(ds[i], rel=1e-12)


def test_natural_parameter_steps_by_ds_over_the_parameter_weight():
    hb = HarmonicBalance(cb.Duffing(c=0.1, k3=1.0, force=0.1), 3)
    problem = ForcedResponse(hb, 0.2, 4.0)  # the frequency is weighted by 1/4
    cont = NaturalParameter(step=StepOptions(ds=0.05, ds_max=0.05, max_points=10))
    branch = cont.run(problem, np.zeros(hb.size), 0.3)
    lam, ds = branch.column("lam"), branch.column("ds")
    w_lam = problem.scale(None)[-1]
    assert len(branch) == 11  # the start and 10 steps
    assert np.allclose(np.diff(lam), ds[1:] / w_lam, rtol=1e-12, atol=0)


def test_the_step_grows_after_easy_and_shrinks_after_hard_correctors():
    opts = StepOptions(ds=0.1, ds_min=1e-3, ds_max=0.5, target_iterations=4, growth=1.6,
                       shrink=0.5)
    cont = PseudoArclength(step=opts)
    assert cont._next_step(0.1, 3) == pytest.approx(0.16)  # easy: grows
    assert cont._next_step(0.1, 4) == 0.1 and cont._next_step(0.1, 6) == 0.1  # on target
    assert cont._next_step(0.1, 7) == pytest.approx(0.05)  # hard: shrinks
    assert cont._next_step(0.4, 1) == 0.5 and cont._next_step(0.0015, 9) == 1e-3  # bounds


def test_newton_converges_in_the_weighted_norm_at_tiny_amplitudes():
    # Duffing(c=0.1, k3=1, force=0.1) scaled by 1e-4 (x -> 1e-4 x): amplitudes ~ 1e-4 and
    # the same folds; the weights (1/x_ref) make the stopping test relative to them
    sysm = cb.Duffing(c=0.1, k3=1e8, force=1e-5)
    b = cb.forced_response(sysm, (0.5, 2.5), harmonics=5)
    hb = HarmonicBalance(sysm, 5)
    peak = max(p.data["amplitude"] for p in b.points)
    assert b.success and 1e-5 < peak < 1e-2 and len(b.special("LP")) == 2  # nonlinear
    for p in b.points:
        if p.u.size == hb.size:
            r = hb.evaluate(p.u, p.lam).residual
            assert np.linalg.norm(r) <= 5e-18  # measured 3.7e-20 (force 1e-5)


class _Rescaled(cb.Duffing):
    """The Duffing oscillator in other units: ``y = S x``, declared through ``dof_scale``."""

    unit = 1.0

    def dof_scale(self):
        return np.full(self.n_dof, self.unit)


@pytest.mark.parametrize("unit", [2.0**20, 2.0**-20])
def test_the_continuation_is_invariant_under_a_change_of_units(unit):
    # m y'' + c y' + k y + (k3 / S^2) y^3 = S F cos(omega t) is the same oscillator for
    # y = S x. With the unit declared (dof_scale = S) the weights are 1/S of the original
    # ones, so every weighted quantity (steps, stopping test, step control) is the same:
    # the same points, and Newton takes the same iterations at each. S is a power of two
    # (exact scaling); an unweighted stopping test takes more (S = 2^20) or fewer iterations
    base = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    model = type("Rescaled", (_Rescaled,), {"unit": unit})(c=0.1, k3=1.0 / unit**2,
                                                             force=0.1 * unit)
    a = cb.forced_response(base, (0.5, 2.5), harmonics=5)
    b = cb.forced_response(model, (0.5, 2.5), harmonics=5)
    assert a.success and len(a.special("LP")) == 2
    assert [p.iterations for p in b.points] == [p.iterations for p in a.points]
    assert [p.label for p in b.points] == [p.label for p in a.points]
    for p, q in zip(a.points, b.points):
        # measured <= 5.1e-15 (u) and 3.4e-16 (omega, ds) relative
        assert np.abs(q.u / unit - p.u).max() <= 5e-13 * np.abs(p.u).max()
        assert q.lam == pytest.approx(p.lam, rel=1e-13)
        assert q.ds == pytest.approx(p.ds, rel=1e-13)
