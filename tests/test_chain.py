"""The cubic chain of the B3 benchmark as a user-defined System (studies/benchmarks/chain.py).

The full 20-DOF benchmark (default ``auto`` against H = 15 and 21) runs in
studies/benchmarks/bench_accuracy.py; here the same model with fewer masses keeps the
suite fast.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

import contband as cb
from contband.analyses.tracer import more_harmonics, relative_changes

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("chain", ROOT / "studies/benchmarks/chain.py")
chain = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(chain)
Chain = chain.Chain


def _fd(f, x, eps):
    return np.column_stack([(f(x + e) - f(x - e)) / (2 * eps) for e in np.eye(x.size) * eps])


@pytest.mark.parametrize("damping", ["modal", "stiffness"])
def test_chain_is_a_valid_system(damping):
    s = Chain(n=5, damping=damping)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(7, 5))
    # the tangent on its pattern is the derivative of the force (finite differences)
    rows, cols = s.tangent_pattern
    t, none = s.nonlinear_tangent(q, q)
    assert none is None
    for j in range(q.shape[0]):
        jfd = _fd(lambda v: s.nonlinear_force(v[None], v[None])[0], q[j], 1e-6)
        dense = np.zeros((5, 5))
        dense[rows, cols] = t[j]
        assert np.abs(dense - jfd).max() <= 1e-7 * np.abs(jfd).max()  # measured 1e-10
        assert np.abs(jfd[np.abs(dense) == 0]).max() <= 1e-9  # nothing outside the pattern
    # the force derives from the spring potential: k3/4 sum e^4 has gradient f_nl
    e = q[0] @ s._d.T
    grad = _fd(lambda v: np.array([0.125 * np.sum((v @ s._d.T) ** 4)]), q[0], 1e-6)[0]
    assert np.allclose(grad, s.nonlinear_force(q[:1], q[:1])[0], rtol=1e-7) and e.size == 6
    # linear modes: omega_n = 2 sin(n pi / (2 (N + 1))) undamped; 1 % modal damping
    lm = cb.linear_modes(s, 5)
    exact = 2 * np.sin(np.arange(1, 6) * np.pi / 12)
    assert np.allclose(lm.omega_undamped, exact, rtol=1e-12)
    if damping == "modal":
        assert np.allclose(lm.damping_ratio, 0.01, rtol=1e-10)
        assert np.allclose(lm.omega, exact * np.sqrt(1 - 0.01**2), rtol=1e-12)
    else:  # stiffness-proportional: zeta_n = zeta omega_n / omega_1
        assert np.allclose(lm.damping_ratio, 0.01 * exact / exact[0], rtol=1e-10)


def test_chain_solver_choice_follows_the_damping_structure():
    # modal damping couples every DOF (dense C): dense LU; a tridiagonal C: banded sparse
    assert not cb.HarmonicBalance(Chain(), 15).sparse
    hb = cb.HarmonicBalance(Chain(damping="stiffness"), 15)
    assert hb.sparse and hb.factor_order() is not None


def test_chain_default_auto_meets_the_tolerance_at_the_peak_and_folds():
    s = Chain(n=8)
    w1 = cb.linear_modes(s, 1).omega[0]
    rng = (0.85 * w1, 1.15 * w1)
    auto = cb.forced_response(s, rng, harmonics="auto")
    ref = cb.forced_response(s, rng, harmonics=15)  # agrees with H = 21 to 7e-8 here
    assert auto.success and auto.settings["accuracy"]["met"]
    assert np.nanmax(auto.column("error_estimate")) <= 1e-4
    for label in ("AM", "LP"):
        a, r = auto.special(label), ref.special(label)
        assert len(a) == len(r) == (1 if label == "AM" else 2)
        for (_, pa), (_, pr) in zip(a, r):
            # the contract: <= tol = 1e-4 up to the estimate's factor 1.6 (measured 8.3e-5)
            assert abs(pa.data["amplitude"] / pr.data["amplitude"] - 1) <= 1.6e-4
            assert abs(pa.lam / pr.lam - 1) <= 1.6e-4
    # H rises only near the resonance
    h = auto.column("harmonics")
    assert h[0] == 4 and h.max() > 4


def test_error_estimate_tracks_the_distance_to_the_converged_branch():
    """One Newton step with more harmonics estimates the error of the point (chain, H = 5)."""
    s = Chain(n=8)
    w1 = cb.linear_modes(s, 1).omega[0]
    b = cb.forced_response(s, (0.9 * w1, 1.1 * w1), harmonics=5, tol=1e-4)
    prob = b.context["holder"]["problem"]
    cont = cb.PseudoArclength()
    ratios = []
    for p in b.points[::4]:
        new, z0, z = more_harmonics({}, prob, p, 21, cont)  # converged, H = 21
        true = max(relative_changes(new, z0, z))
        if true > 1e-8:
            ratios.append(true / p.data["error_estimate"])
    ratios = np.array(ratios)
    assert ratios.size > 5
    # measured 1.00 ... 1.14; documented: within a factor 1.6 (studies/harmonic_accuracy)
    assert 0.7 <= ratios.min() and ratios.max() <= 1.6
    # fixed H with a tolerance: every point checked, the misses flagged with code 3
    flags = b.column("accuracy_flag")
    met = b.column("tolerance_met")
    assert np.all(np.isfinite(met)) and np.all((flags == 3) == (met == 0))
    assert np.any(flags == 3) and not b.settings["accuracy"]["met"]
