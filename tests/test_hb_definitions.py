"""Harmonic balance against its definitions: the force's harmonics and the state's layout.

A harmonic force ``Excitation(k, cos, sin)`` is :math:`\\cos\\cdot\\cos k\\tau +
\\sin\\cdot\\sin k\\tau`; on a linear oscillator the HB solution is the closed-form
response :math:`\\hat q_k = \\hat f_k / (K - k^2\\omega^2 M + ik\\omega C)` of that harmonic
only, and on a nonlinear one a sine force gives the cosine-forced motion a quarter period
later. Zero padding keeps the Fourier series; truncation keeps the harmonics up to H.
"""

import numpy as np
import pytest

from contband.analyses.problems import ForcedResponse
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance, synthesize
from contband.systems._base import Excitation, Parameter, System

M, C, K, K3 = 1.2, 0.08, 0.9, 0.6


class _Forced(System):
    """A Duffing oscillator forced by one harmonic: cos and sin parts."""

    name = "forced_harmonic"
    parameters = (Parameter("harmonic", 1, "", "harmonic of the force", kind="int"),
                  Parameter("f_cos", 0.0, "N", "cosine part"),
                  Parameter("f_sin", 0.0, "N", "sine part"),
                  Parameter("k3", K3, "N/m^3", "cubic stiffness"))

    @property
    def n_dof(self):
        return 1

    def mass(self):
        return np.array([[M]])

    def damping(self):
        return np.array([[C]])

    def stiffness(self):
        return np.array([[K]])

    def nonlinear_force(self, q, qd):
        return self.p["k3"] * q**3

    def nonlinear_tangent(self, q, qd):
        return 3.0 * self.p["k3"] * q**2, None

    def excitation(self):
        return (Excitation(int(self.p["harmonic"]), np.array([self.p["f_cos"]]),
                           np.array([self.p["f_sin"]])),)


def _solve(system, h, omega):
    """The periodic solution at ``omega`` (Newton from rest); coefficients (2H + 1, 1)."""
    hb = HarmonicBalance(system, h)
    problem = ForcedResponse(hb, 1.0, omega)
    point = PseudoArclength().start(problem, np.zeros(hb.size), omega)
    assert point is not None
    return hb.coefficients(point.u)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_linear_response_to_each_harmonic_is_the_closed_form(k):
    w = 0.8
    z = K - (k * w) ** 2 * M + 1j * k * w * C
    for f_cos, f_sin in ((0.3, 0.0), (0.0, 0.3), (0.2, -0.1)):
        X = _solve(_Forced(harmonic=k, f_cos=f_cos, f_sin=f_sin, k3=0.0), 3, w)
        q = (f_cos - 1j * f_sin) / z  # complex amplitude a_k - i b_k
        want = np.zeros(7)
        want[2 * k - 1], want[2 * k] = q.real, -q.imag
        assert np.abs(X[:, 0] - want).max() <= 1e-13 * abs(q)  # measured 1e-16


def test_a_sine_force_gives_the_cosine_motion_a_quarter_period_later():
    w, h = 1.3, 7
    Xc = _solve(_Forced(f_cos=0.5), h, w)
    Xs = _solve(_Forced(f_sin=0.5), h, w)
    assert np.abs(Xc[5:7]).max() > 1e-4  # nonlinear: the third harmonic is there
    tau = np.linspace(0.0, 2 * np.pi, 41)
    # sin(tau) = cos(tau - pi/2): q_sin(tau) = q_cos(tau - pi/2)
    qc, qs = synthesize(Xc, tau - np.pi / 2)[:, 0], synthesize(Xs, tau)[:, 0]
    assert np.abs(qs - qc).max() <= 1e-12 * np.abs(qc).max()  # measured 2e-16


def test_padding_is_exact_and_truncation_keeps_the_harmonics_up_to_h():
    rng = np.random.default_rng(2)
    n_dof, h = 3, 5
    X = rng.standard_normal((2 * h + 1, n_dof))
    tau = np.linspace(0.0, 2 * np.pi, 23)
    padded = HarmonicBalance.pad(X.ravel(), n_dof, 8).reshape(-1, n_dof)
    assert padded.shape == (17, n_dof) and np.array_equal(padded[: 2 * h + 1], X)
    assert not padded[2 * h + 1:].any()
    assert np.allclose(synthesize(padded, tau), synthesize(X, tau), rtol=0, atol=1e-13)
    for h_new in (1, 2, 4):
        cut = HarmonicBalance.pad(X, n_dof, h_new).reshape(-1, n_dof)
        assert np.array_equal(cut, X[: 2 * h_new + 1])  # a_0, a_1, b_1, ..., a_H, b_H
