"""ε2 against its definition on motions whose nonlinear force has a closed-form spectrum.

``HarmonicBalance.epsilon2`` (docs/theory.md §5) estimates the harmonics beyond H by
:math:`\\hat Q_k = -Z_k^{-1}\\hat R_k` for :math:`H < k \\le \\max(2H, H + 2)` and divides
their norm by that of harmonics 1..H. For a Duffing force :math:`k_2q^2 + k_3q^3` and a
motion with a few cosines the Fourier coefficients of the force follow from the
product-to-sum formulas, so the estimate is known exactly; a phase shift of the motion
(sines) must not change it, and neither must the path that computes it (batched dense
solves, or one solve per harmonic when the system has a harmonic operator).
"""

import numpy as np
import pytest

from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import Parameter, System
from contband.systems.duffing import Duffing

M, C, K, K2, K3 = 1.3, 0.07, 0.9, 0.4, 0.7
OMEGA, XI = 1.21, 0.03


def _z(k: int, k_lin: float = K) -> complex:
    """Dynamic stiffness of harmonic k (EPMC damping included)."""
    w = k * OMEGA
    return k_lin - w * w * M + 1j * w * (C - XI * M)


def _state(hb: HarmonicBalance, cosines: dict[int, float], phase: float) -> np.ndarray:
    """Coefficients of q(tau) = sum_k A_k cos(k (tau + phase)) (cos and sin rows)."""
    X = np.zeros((2 * hb.n_harmonics + 1, hb.n_dof))
    for k, a in cosines.items():
        X[2 * k - 1] = a * np.cos(k * phase)
        X[2 * k] = -a * np.sin(k * phase)
    return X.ravel()


def _closed_form_h1(a: float) -> float:
    """H = 1, q = A cos tau: harmonics 2 (k2 A^2 / 2) and 3 (k3 A^3 / 4) are estimated."""
    q2 = (K2 * a * a / 2) / _z(2)
    q3 = (K3 * a**3 / 4) / _z(3)
    return float(np.sqrt(abs(q2) ** 2 + abs(q3) ** 2) / a)


def _closed_form_h3(a: float, b: float) -> float:
    """H = 3, q = A cos tau + B cos 3tau, k2 = 0: harmonics 4..6 are estimated.

    (A c1 + B c3)^3 has harmonics 1, 3, 5, 7, 9; of 4..6 only harmonic 5, with
    coefficient 3 A^2 B / 4 + 3 A B^2 / 4 (c1^2 c3 and c1 c3^2 by product-to-sum).
    Harmonic 7 (3 A B^2 / 4) lies beyond 2H and must not count.
    """
    q5 = (K3 * 0.75 * (a * a * b + a * b * b)) / _z(5)
    return float(abs(q5) / np.hypot(a, b))


@pytest.mark.parametrize("phase", [0.0, 0.7])
def test_epsilon2_of_one_cosine_equals_the_closed_form(phase):
    hb = HarmonicBalance(Duffing(mass=M, c=C, k=K, k2=K2, k3=K3), 1)
    for a in (0.05, 0.4, 1.5):
        got = hb.epsilon2(_state(hb, {1: a}, phase), OMEGA, XI)
        want = _closed_form_h1(a)
        assert got == pytest.approx(want, rel=1e-12)  # measured 2e-16


@pytest.mark.parametrize("phase", [0.0, 0.7])
def test_epsilon2_stops_at_twice_the_harmonic_count(phase):
    hb = HarmonicBalance(Duffing(mass=M, c=C, k=K, k3=K3), 3)
    for a, b in ((0.3, 0.05), (1.0, 0.4)):
        got = hb.epsilon2(_state(hb, {1: a, 3: b}, phase), OMEGA, XI)
        want = _closed_form_h3(a, b)
        assert got == pytest.approx(want, rel=1e-12)  # measured 3e-16
        # the harmonic 2H + 1 = 7 is there and would change the estimate by far more
        q7 = abs(K3 * 0.75 * a * b * b / _z(7)) / np.hypot(a, b)
        assert np.hypot(want, q7) - want > 1e-6 * want
    # a given coarse n_time samples on the estimate's own grid: the same value
    coarse = HarmonicBalance(Duffing(mass=M, c=C, k=K, k3=K3), 3, n_time=13)
    x = _state(coarse, {1: 1.0, 3: 0.4}, phase)
    assert coarse.epsilon2(x, OMEGA, XI) == pytest.approx(_closed_form_h3(1.0, 0.4), rel=1e-12)


class _SplitStiffness(System):
    """A Duffing oscillator whose stiffness k = k_m + k_z is split: k_z by a harmonic operator.

    The operator Z_k = k_z for every harmonic (and the static one) is the same dynamic
    stiffness, so every result equals that of ``Duffing`` with stiffness k; ε2 is then
    computed harmonic by harmonic (the path of condensed fluids).
    """

    name = "split_duffing"
    parameters = (Parameter("k_z", 0.3, "N/m", "stiffness carried by the operator"),)

    @property
    def n_dof(self):
        return 1

    def mass(self):
        return np.array([[M]])

    def damping(self):
        return np.array([[C]])

    def stiffness(self):
        return np.array([[K - self.p["k_z"]]])

    def nonlinear_force(self, q, qd):
        return (K2 + K3 * q) * q**2

    def nonlinear_tangent(self, q, qd):
        return (2.0 * K2 + 3.0 * K3 * q) * q, None

    def harmonic_operator(self, k, omega):
        return np.array([[self.p["k_z"] + 0j]]), np.zeros((1, 1), complex)


def test_epsilon2_through_a_harmonic_operator_equals_the_closed_form():
    hb = HarmonicBalance(_SplitStiffness(), 1)
    x = _state(hb, {1: 0.4}, 0.3)
    assert hb.epsilon2(x, OMEGA, XI) == pytest.approx(_closed_form_h1(0.4), rel=1e-12)
    hb3 = HarmonicBalance(_SplitStiffness(), 3)
    hb3_ref = HarmonicBalance(Duffing(mass=M, c=C, k=K, k2=K2, k3=K3), 3)
    x3 = _state(hb3, {1: 1.0, 2: 0.2, 3: 0.4}, 0.3)
    # k2 != 0 fills every harmonic: the per-harmonic path against the batched one
    assert hb3.epsilon2(x3, OMEGA, XI) == pytest.approx(hb3_ref.epsilon2(x3, OMEGA, XI),
                                                        rel=1e-12)
