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
