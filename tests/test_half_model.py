"""The half model (``half_model="yes"``, y >= 0 meshed) against the whole model.

With single slit-edge nodes the coarse mesh has two elements across the band, so the
half mesh is exactly one half of the whole mesh and the symmetric solution of the whole
model is the half model's: every formulation must give the same string motion, linear
mode and added mass to round-off. The symmetry factor (2: the structure carries the load
of both halves) enters the coupling block of the ``full`` formulation, the condensed
operator of ``decomposed``/``modal`` and the static added mass; each is checked here.
"""

import numpy as np
import pytest

from contband.analyses.problems import ForcedResponse
from contband.analyses.response import linear_guess
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems.fluid.band import BandInAir

SAME_MESH = dict(mesh_level=0, n_elements=6, velocity=0.5, slit_edges="single")


def _pair(**kw):
    return [BandInAir(half_model=h, **SAME_MESH, **kw) for h in ("no", "yes")]


def _string_motion(band: BandInAir, harmonics: int, f: float) -> np.ndarray:
    """The forced periodic motion of the string at F = f (Newton from the linear response)."""
    hb = HarmonicBalance(band, harmonics)
    w = f * band.omega_l0
    x0 = linear_guess(hb, w)
    problem = ForcedResponse(hb, float(np.abs(x0).max()), w)
    point = PseudoArclength().start(problem, x0, w)
    assert point is not None
    return hb.coefficients(point.u)[:, : band.string.n_dof]


def test_the_meshes_are_one_and_its_half():
    whole, half = _pair()
    assert half.mesh.symmetry_factor == 2.0 and whole.mesh.symmetry_factor == 1.0
    on_plane = np.count_nonzero(np.isclose(whole.mesh.nodes[:, 1], 0.0))
    assert 2 * half.n_fluid - on_plane == whole.n_fluid


@pytest.mark.parametrize("form", ["full", "decomposed", "modal"])
@pytest.mark.parametrize("rad", ["none", "all"])
def test_half_model_forced_motion_equals_the_whole_model(form, rad):
    # A/L = 0.004 at F = 0.27 with 3 harmonics: nonlinear, near the first air resonance
    whole, half = _pair(formulation=form, radiation=rad, force=0.5, damping=0.002)
    xw, xh = (_string_motion(b, 3, 0.27) for b in (whole, half))
    assert np.abs(xw[1:3]).max() > 5e-3  # the fundamental carries the motion
    # measured 1.9e-16 (full) to 2.5e-15 (modal)
    assert np.abs(xh - xw).max() <= 3e-13 * np.abs(xw).max()


def test_half_model_linear_mode_and_added_mass_equal_the_whole_model():
    for form in ("decomposed", "full"):
        whole, half = _pair(formulation=form, radiation="all")
        mw, mh = whole.static_added_mass(), half.static_added_mass()
        assert np.abs(mh - mw).max() <= 6e-14 * np.abs(mw).max()  # measured 6.2e-16
        assert half.added_mass_ratio(1) == pytest.approx(whole.added_mass_ratio(1), rel=3e-14)
        w = 0.27 * whole.omega_l0
        zw, zh = whole.condensed_operator(w), half.condensed_operator(w)
        assert np.abs(zh - zw).max() <= 3e-14 * np.abs(zw).max()  # measured 2.0e-16
    (ow, xw, _), (oh, xh, _) = (b.coupled_linear_mode(1) for b in _pair(radiation="all"))
    assert oh == pytest.approx(ow, rel=3e-14)  # measured 2.2e-16
    assert np.abs(xh - xw).max() <= 4e-12 * np.abs(xw).max()  # measured 3.7e-14
