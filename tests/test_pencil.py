"""Pressure blocks solved through their pencil's eigenvectors change no answer.

The fully coupled band's pressure block of harmonic ``k`` is :math:`H - (k\\omega)^2L`;
:class:`~contband._core.linalg.BlockSchur` solves it in the modal coordinates of the
pencil :math:`(H, L)` (:mod:`contband._core.pencil`) instead of a sparse LU. Checked: the
same solutions and determinant signs as a dense LU and as the LU path, on bordered
Jacobians of forced responses; blocks that are not the pencil (a wrong pencil, radiation
damping, a pencil above ``PENCIL_MAX``) keep the LU; ``epsilon2`` alike; a branch of the
full formulation is the one the LU path gives, with the modal path active throughout.
"""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband._core import pencil as pencil_module
from contband._core.linalg import Factorization, bordered, factorize
from contband._core.pencil import SymmetricPencil
from contband.analyses.problems import ForcedResponse
from contband.analyses.response import linear_guess
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems.fluid.band import BandInAir

COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5, force=0.02, damping=0.002)


def _jacobian(band, h=3, seed=0):
    hb = HarmonicBalance(band, h)
    w = 0.27 * band.omega_l0
    rng = np.random.default_rng(seed)
    x = linear_guess(hb, w) * (1 + 0.2 * rng.standard_normal(hb.size))
    ev = hb.evaluate(x, w, jacobian=True)
    row = rng.standard_normal(hb.size + 1)
    return hb, ForcedResponse(hb, 1.0, w), bordered(ev.jac_x, ev.dr_domega, row), rng


def _modal_blocks(f):
    """Blocks of a factorization solved in modal coordinates."""
    schur = f._schur
    return 0 if schur is None else sum(len(g.entries) for g in schur._modal)


def _modal_pairs(f):
    """Pair blocks (harmonics k >= 1) of a factorization solved in modal coordinates."""
    schur = f._schur
    return 0 if schur is None else sum(e["halves"] == 2 for g in schur._modal
                                       for e in g.entries)


def _check(f, a, rhs, ref=None):
    d = a.toarray()
    x = f.solve(rhs)
    x0 = np.linalg.solve(d, rhs) if ref is None else ref.solve(rhs)
    # backward error of a plain LU's size (measured 2e-22 in this scaling) and the same
    # solution as a dense LU (measured 9e-13, the LU path alike: the matrix's conditioning)
    eta = np.abs(d @ x - rhs).max() / (np.abs(d).sum(axis=1).max() * np.abs(x).max()
                                       + np.abs(rhs).max())
    assert eta <= 1e-15
    assert np.abs(x - x0).max() <= 1e-10 * np.abs(x0).max()
    assert f.det_sign == int(np.sign(np.linalg.slogdet(d)[0]))


@pytest.mark.parametrize("flip", [1.0, -1.0])
def test_pencil_elimination_solves_like_lu(flip):
    band = BandInAir(formulation="full", **COARSE)
    hb, prob, a, rng = _jacobian(band)
    a = a.tolil()
    a[-1, :] = flip * a[-1, :].toarray()  # the determinant changes sign with the row
    a = a.tocsr()
    f = factorize(a, prob)
    lu = Factorization(a, prob.factor_blocks)  # no pencils: the sparse LU per block
    # every pair block of every symmetry class (the random row couples them all) and the
    # static blocks without the pressure gauge
    assert _modal_blocks(f) >= 4 * hb.n_harmonics
    assert _modal_blocks(lu) == 0
    assert f.det_sign == lu.det_sign
    for rhs in (rng.standard_normal(hb.size + 1), rng.standard_normal((hb.size + 1, 3))):
        _check(f, a, rhs)
        _check(f, a, rhs, ref=lu)


def test_blocks_that_are_not_the_pencil_keep_the_lu(monkeypatch):
    band = BandInAir(formulation="full", **COARSE)
    hb, prob, a, rng = _jacobian(band)
    # a wrong pencil (another mass, not a multiple of it): no pair block matches it (the
    # static blocks, the pencil at s = 0, may)
    wrong = [SymmetricPencil(p.k, p.m + sp.diags(p.m.diagonal())) for p in hb.group_pencils()]
    f = Factorization(a, prob.factor_blocks, pencils=wrong * (hb.n_harmonics + 1))
    assert _modal_pairs(f) == 0 and _modal_pairs(factorize(a, prob)) > 0
    _check(f, a, rng.standard_normal(hb.size + 1))
    # radiation damping: the pairs are complex (A + iB), not a real pencil's
    damped = BandInAir(formulation="full", radiation="all", **COARSE)
    hb, prob, a, rng = _jacobian(damped)
    f = factorize(a, prob)
    assert _modal_pairs(f) == 0
    _check(f, a, rng.standard_normal(hb.size + 1))
    # a pencil too large for the dense eigendecomposition
    monkeypatch.setattr(pencil_module, "PENCIL_MAX", 50)  # classes of 86 and 108
    hb, prob, a, rng = _jacobian(BandInAir(formulation="full", **COARSE), seed=1)
    f = factorize(a, prob)
    assert _modal_blocks(f) == 0
    _check(f, a, rng.standard_normal(hb.size + 1))


def test_a_pencil_needs_symmetric_definite_matrices():
    k = sp.csr_matrix(np.array([[2.0, 1.0], [0.0, 3.0]]))
    assert SymmetricPencil(k, sp.identity(2)).eig() is None  # K not symmetric
    assert SymmetricPencil(sp.identity(2), -sp.identity(2)).eig() is None  # M not definite
    lam, phi = SymmetricPencil(k + k.T, 2.0 * sp.identity(2)).eig()
    assert np.allclose(phi.T @ (2.0 * phi), np.eye(2), atol=1e-14)
    # the band's pressure classes: backward errors of rounding size (measured 1.6e-15 ..
    # 2.2e-15 here; 1.8e-15 .. 4.0e-15 in the paper layout at mesh levels 0 and 1)
    hb = HarmonicBalance(BandInAir(formulation="full", **COARSE), 1)
    for p in hb.group_pencils():
        assert p.eig() is not None and p.backward <= 1e-13


def test_epsilon2_through_the_pencil_equals_the_lu(monkeypatch):
    band = BandInAir(formulation="full", **COARSE)
    hb = HarmonicBalance(band, 3)
    w = 0.27 * band.omega_l0
    # every harmonic populated (decaying like 1/k^2): a sizeable estimate
    k = np.concatenate([[1.0], np.repeat(np.arange(1, 4), 2)])
    x = (1e-4 * np.random.default_rng(0).standard_normal((7, hb.n_dof)) / k[:, None] ** 2
         ).ravel()
    e_pencil = hb.epsilon2(x, w)
    calls = []
    orig = pencil_module.PencilSolver.__init__

    def spy(self, *args):
        calls.append(1)
        orig(self, *args)

    monkeypatch.setattr(pencil_module.PencilSolver, "__init__", spy)
    assert hb.epsilon2(x, w) == e_pencil and calls  # the pencil path was taken
    monkeypatch.setattr(type(hb), "group_pencils", lambda self: [])
    e_lu = hb.epsilon2(x, w)
    assert e_pencil > 1e-6
    assert e_pencil == pytest.approx(e_lu, rel=1e-12)  # measured 2.6e-15


def test_the_full_formulation_branch_is_the_lu_branch(monkeypatch):
    # bench_table1's force and damping: the curve bends over (a peak and two folds)
    band = BandInAir(formulation="full", **dict(COARSE, force=0.5, damping=0.5))
    w = (0.22 * band.omega_l0, 0.31 * band.omega_l0)
    used = []
    orig = pencil_module.ModalBlocks.eliminate

    def spy(self, schur):
        used.append(len(self.entries))
        orig(self, schur)

    monkeypatch.setattr(pencil_module.ModalBlocks, "eliminate", spy)
    modal = cb.forced_response(band, w, harmonics=4)
    n_fact = modal.settings["counters"]["n_factorizations"]
    # the modal path at every factorization of the branch (the pair blocks of the loaded
    # class, H = 4; the start's linear solves at H = 1 have two blocks)
    assert sum(u >= 4 for u in used) >= n_fact
    monkeypatch.setattr(HarmonicBalance, "factor_pencils", lambda self: None)
    monkeypatch.setattr(HarmonicBalance, "group_pencils", lambda self: [])
    lu = cb.forced_response(band, w, harmonics=4)
    assert len(lu) == len(modal)
    sa, sb = modal.special(), lu.special()
    assert [p.label for _, p in sa] == [p.label for _, p in sb] == ["AM", "LP", "LP", "EP"]
    # measured: frequencies to 7e-16, amplitudes to 4e-15, every point's frequency to 5e-15
    for (_, a), (_, b) in zip(sa, sb):
        assert a.lam == pytest.approx(b.lam, rel=1e-12)
        assert a.data["amplitude"] == pytest.approx(b.data["amplitude"], rel=1e-11)
    ua = np.array([p.lam for p in modal.points])
    ub = np.array([p.lam for p in lu.points])
    assert np.abs(ua - ub).max() <= 1e-12 * np.abs(ub).max()
