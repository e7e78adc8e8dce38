"""Linear frequencies of the band in air ([KL09] Fig. 2): convergence, added mass, damping."""

import numpy as np
import pytest

from contband.references import moving_string_frequencies, stationary_added_mass_frequency
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.linear_air import (
    linear_frequency,
    modal_mass_ratio,
)
from contband.systems.linear import coupled_mode
from contband.systems.string.vacuum import VacuumString


def _band(**kw):
    kw.setdefault("mesh_level", 0)
    return BandInAir(**kw)


# mesh convergence with an observed rate: tests/test_band.py (exact-slit meshes); the
# paper-like layout with doubled edge nodes converges non-monotonically (docs/fluid.md)


def test_static_added_mass_formula_at_rest_and_compressibility():
    out = {}
    for c in (343.0, 1e5):
        b = _band(sound_speed=c)
        f, zeta, phi = linear_frequency(b)
        assert abs(zeta) < 1e-16  # closed box, no damping: round-off only (measured 2.6e-19)
        mu = modal_mass_ratio(b, phi)
        m, k = b.string.mass(), b.string.stiffness()
        m = m.toarray() if hasattr(m, "toarray") else m
        k = k.toarray() if hasattr(k, "toarray") else k
        # vacuum Rayleigh quotient of the coupled shape (FE discretisation error of the
        # string, 0.3 %, is common to both sides)
        f_vac = np.sqrt(np.real(np.vdot(phi, k @ phi) / np.vdot(phi, m @ phi))) / b.omega_l0
        out[c] = (f, f_vac * stationary_added_mass_frequency(1, 0.0, mu), mu)
    f_inc, pred_inc, mu = out[1e5]
    assert 5 < mu < 30
    assert f_inc == pytest.approx(pred_inc, rel=5e-7)  # measured 4.8e-9
    f343, pred343, _ = out[343.0]
    compress = f343 / pred343 - 1.0
    # compressibility at c = 343 m/s changes the air's effect slightly (measured -4.1e-4)
    assert 1e-5 < abs(compress) < 2e-3
    # ... and at leading order as 1/c^2: measured ratio 0.998 of (343 / 1e5)^2
    ratio = (f_inc / pred_inc - 1) / compress
    assert ratio == pytest.approx((343.0 / 1e5) ** 2, rel=0.02)


@pytest.mark.parametrize("v", [0.0, 0.5, 0.9])
def test_air_lowers_subcritical_frequency(v):
    f_air = linear_frequency(_band(velocity=v))[0]
    f_vac = linear_frequency(VacuumString(velocity=v))[0]
    # stationary added mass mu > 5: F_air/F_vac < 1/sqrt(1 + 5 (1 - V^2))
    assert f_air < f_vac / np.sqrt(1.0 + 5.0 * (1.0 - v * v))
    # the 12-element FE error of the vacuum string (measured 2.9e-3, 7.3e-3, 1.9e-2;
    # its O(h^2) convergence is tested in test_string_backbone.py)
    assert f_vac == pytest.approx(moving_string_frequencies(1, v), rel=0.03)


def test_coupled_frequency_vanishes_at_critical_speed():
    f99 = linear_frequency(_band(velocity=0.99))[0]
    f0 = linear_frequency(_band(velocity=0.0))[0]
    assert f99 < 0.1 * f0 and f99 < 0.03  # divergence stays at V = 1


def test_radiation_damping_and_modal_equals_decomposed():
    b = _band(radiation="all")
    w_d, xi_d, phi_d = coupled_mode(b, 1)
    assert xi_d > 0
    w_m, xi_m, phi_m = coupled_mode(b.with_params(formulation="modal", n_modes=0), 1)
    # measured 3.2e-14, 8.6e-13 and 9.8e-15 (|phi| = 1)
    assert abs(w_m - w_d) <= 3e-12 * w_d
    assert abs(xi_m - xi_d) <= 9e-11 * xi_d
    assert np.max(np.abs(phi_m - phi_d)) < 1e-12
