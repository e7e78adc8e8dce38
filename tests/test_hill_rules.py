"""Hill's method's selection rule on vectors whose harmonic content is known.

The physical copy of a Floquet exponent is the one whose eigenvector, written in the
complex basis e^{ik tau}, is centred on harmonic 0; a vector made of harmonic +k alone
(the real layout's a_k = 1, b_k = i, i.e. z_k = (a_k - i b_k)/2 = 1, z_-k = 0) has
centroid +k, one of harmonic -k has centroid -k (docs/stability.md).
"""

import numpy as np
import pytest

from contband.analyses.stability import _centroids


@pytest.mark.parametrize("k", [1, 2, 3])
def test_a_vector_of_one_complex_harmonic_is_centred_on_it(k):
    h, n = 4, 2
    for sign, b in ((+1, 1j), (-1, -1j)):
        v = np.zeros((2 * h + 1, n), complex)
        v[2 * k - 1, 0], v[2 * k, 0] = 1.0, b  # harmonic +k (b = i) or -k (b = -i)
        assert _centroids(v.reshape(-1, 1), h, n)[0] == pytest.approx(sign * k, abs=1e-15)


def test_centroids_weigh_the_harmonics_by_their_energy():
    h, n = 3, 1
    v = np.zeros((2 * h + 1, n), complex)
    v[0] = 1.0  # harmonic 0: |z_0|^2 = 1
    v[3], v[4] = 2.0, 2j  # harmonic +2: z_2 = (2 - i 2i)/2 = 2, |z_2|^2 = 4
    # centroid (0 * 1 + 2 * 4) / (1 + 4)
    assert _centroids(v.reshape(-1, 1), h, n)[0] == pytest.approx(8 / 5, rel=1e-14)
    # over a subset of the DOFs only
    w = np.zeros((2 * h + 1, 2), complex)
    w[:, 0], w[0, 1] = v[:, 0], 5.0
    assert _centroids(w.reshape(-1, 1), h, 2, np.array([0]))[0] == pytest.approx(8 / 5)


def test_a_conservative_backbone_point_has_exactly_two_trivial_multipliers():
    """Phase and the neighbouring member of the family: both at +1, removed; the other
    2n - 2 multipliers of the conservative orbit lie on the unit circle away from +1."""
    import contband as cb
    from contband.analyses.stability import floquet

    sysm = cb.CoupledDuffing(kc=0.3)
    b = cb.backbone(sysm, (0.05, 0.5), mode=1, harmonics=5, max_points=8)
    p = b.points[-2]
    problem = b.context["holder"]["by_size"][p.u.size]
    x, omega, xi = problem.state(p.u, p.lam)
    fl = floquet(problem.hb, x, omega, xi, autonomous=True)
    # measured 1.4e-8 (the Jordan block at +1 splits by the square root of rounding)
    assert fl.trivial.size == 2 and np.abs(fl.trivial - 1).max() < 1e-6
    assert fl.multipliers.size == 2 * sysm.n_dof - 2
    assert np.abs(np.abs(fl.multipliers) - 1).max() < 1e-13  # measured 1.1e-16
    assert np.abs(fl.multipliers - 1).min() > 0.5  # measured 1.50
