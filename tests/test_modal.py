"""The tracking step of :mod:`contband.systems.modal`: nearest eigenpairs without the QZ."""

import numpy as np
import pytest
import scipy.linalg as sla

import contband as cb
from contband.systems import modal


def _string(n_elements=24, velocity=1.4, share=0.7, air=0.0, damping=0.0):
    """(M, C, K) of a string's transverse block at tension share * m v^2 (K indefinite)."""
    s = cb.VacuumString(velocity=velocity, n_elements=n_elements)
    w = np.asarray(s.w_dofs)
    m, g = s.mass()[np.ix_(w, w)], s.damping()[np.ix_(w, w)]
    t0 = float(s.p["tension"])
    lap = s.stiffness()[np.ix_(w, w)] / (t0 * (1.0 - velocity**2))
    k = (share - 1.0) * velocity**2 * t0 * lap
    if air:  # a dense symmetric positive added mass, as the incompressible air's
        x = np.random.default_rng(3).standard_normal((w.size, w.size))
        m = m + air * np.abs(m).max() * (x @ x.T) / w.size
    c = 0.5 * (g - g.T) + damping * m  # skew (gyroscopic) + dissipative
    return m, c, k


def _qz(m, c, k):
    n = m.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m]])
    lam, vec = sla.eig(a, b)
    ok = np.isfinite(lam)
    return lam[ok], vec[:n, ok] / np.linalg.norm(vec[:n, ok], axis=0)


CASES = {"gyroscopic": {}, "added mass": {"air": 0.5}, "damped": {"damping": 30.0},
         "subcritical": {"velocity": 0.6, "share": 1.5}}


@pytest.mark.parametrize("case", CASES)
def test_tracking_step_matches_the_qz(case):
    """Eigenvalues of the Cholesky-reduced standard problem and inverse-iteration shapes
    against the QZ of the pencil with eigenvectors (47 DOFs): measured at most 1.4e-13
    relative to |lambda|, 1 - MAC 4.4e-16 and residual ||Q(lambda) x|| / ||Q|| 7.5e-16."""
    m, c, k = _string(48, **CASES[case])
    lam0, vec0 = _qz(m, c, k)
    tol = 1e-8 * np.abs(lam0).max()
    up = lam0.imag >= -tol
    near = 1j * 1.001 * np.sort(lam0[up & (lam0.imag > tol)].imag)[2]
    lam, vec, neutral = modal.neutral_modes(m, c, k, 1e-8, near=near)
    assert lam.size == 8 and np.all(lam.imag >= -tol)
    # the 8 nearest with Im lambda >= 0 (a flutter pair is a tie: compare distances)
    assert np.allclose(np.sort(np.abs(lam - near)), np.sort(np.abs(lam0[up] - near))[:8],
                       rtol=1e-10, atol=0.0)
    j = np.array([np.argmin(np.abs(lam0 - z)) for z in lam])
    assert np.unique(j).size == 8
    assert np.all(np.abs(lam - lam0[j]) <= 1.5e-11 * np.abs(lam))
    mac = np.abs(np.sum(vec0[:, j].conj() * vec, axis=0))
    assert np.all(1.0 - mac <= 5e-14)
    all0, _, neutral0 = modal.neutral_modes(m, c, k, 1e-8)
    same = [np.argmin(np.abs(all0 - z)) for z in lam]
    assert np.array_equal(neutral, neutral0[same])
    for z, x in zip(lam, vec.T, strict=True):
        q = z * z * m + z * c + k
        assert np.linalg.norm(q @ x) <= 1e-13 * np.linalg.norm(q)


def test_eigenvalues_without_cholesky():
    """A singular (massless DOF) or unsymmetric M: the QZ of the pencil, infinite
    eigenvalues dropped; the shapes still by inverse iteration."""
    m, c, k = _string(12)
    m[0, :] = m[:, 0] = 0.0
    k[0, 0] = 2.0 * abs(k[0, 0])  # a static (massless) DOF
    lam0, _ = _qz(m, c, k)
    near = 1j * np.sort(lam0[lam0.imag > 1e-6 * np.abs(lam0).max()].imag)[0]
    lam, vec, _ = modal.neutral_modes(m, c, k, 1e-8, near=near)
    assert np.all(np.isfinite(lam)) and lam.size == 8
    assert np.all([np.min(np.abs(lam0 - z)) <= 1e-11 * abs(z) for z in lam])
    m2 = m + 1e-3 * np.triu(np.abs(m), 1)  # unsymmetric
    m2[0, 0] = 1.0
    lam2, _, _ = modal.neutral_modes(m2, c, k, 1e-8, near=near)
    ref, _ = _qz(m2, c, k)
    assert np.all([np.min(np.abs(ref - z)) <= 1e-11 * abs(z) for z in lam2])


def test_semisimple_double_eigenvalue_gets_independent_shapes():
    """Two identical uncoupled oscillators: lambda = i twice; the shapes span the plane."""
    m, c, k = np.eye(3), np.zeros((3, 3)), np.diag([1.0, 1.0, 4.0])
    lam, vec, neutral = modal.neutral_modes(m, c, k, 1e-8, near=1.01j, count=3)
    assert np.allclose(lam, [1j, 1j, 2j], atol=1e-14) and neutral.all()
    assert np.allclose(vec[2, :2], 0.0, atol=1e-14)
    # independent: measured |det| = 0.43 (unit columns; parallel: 0, orthogonal: 1)
    assert abs(np.linalg.det(vec[:2, :2])) > 0.2


def test_arnoldi_path_agrees_with_the_dense_path(monkeypatch):
    """Above DENSE_LIMIT: shift-invert Arnoldi through the n x n Q(sigma); same pairs."""
    m, c, k = _string(48, air=0.5)
    near = 1j * 1.001 * np.sort(_qz(m, c, k)[0].imag)[48 + 1]
    lam, vec, neutral = modal.neutral_modes(m, c, k, 1e-8, near=near)
    monkeypatch.setattr(modal, "DENSE_LIMIT", 0)
    lam_a, vec_a, neutral_a = modal.neutral_modes(m, c, k, 1e-8, near=near)
    for z, x, nz in zip(lam_a, vec_a.T, neutral_a, strict=True):
        j = np.argmin(np.abs(lam - z))
        assert abs(lam[j] - z) <= 1e-10 * abs(z)
        assert abs(abs(np.vdot(vec[:, j], x)) - 1.0) <= 1e-9
        assert neutral[j] == nz


def test_arnoldi_without_convergence_falls_back_to_the_dense_step(monkeypatch):
    import scipy.sparse.linalg as spla

    m, c, k = _string(24)
    near = 1j * 1.001 * np.sort(_qz(m, c, k)[0].imag)[24]
    lam, vec, neutral = modal.neutral_modes(m, c, k, 1e-8, near=near)

    def fails(*args):
        raise spla.ArpackNoConvergence("no convergence", np.empty(0), np.empty((0, 0)))

    monkeypatch.setattr(modal, "_shift_invert", fails)
    monkeypatch.setattr(modal, "DENSE_LIMIT", 0)
    lam_f, vec_f, neutral_f = modal.neutral_modes(m, c, k, 1e-8, near=near)
    assert np.array_equal(lam_f, lam) and np.array_equal(neutral_f, neutral)
    assert np.array_equal(vec_f, vec)
