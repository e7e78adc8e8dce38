"""Fast fluid solvers are exact: the reduced condensation basis and the block elimination.

``CondensationBasis`` (decomposed formulation) must return the directly solved
condensed operator to the accuracy its residual bound implies; ``BlockSchur`` (full
formulation) must solve and give the determinant sign like a plain LU.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import contband as cb
from contband._core.linalg import BlockSchur, Factorization, bordered
from contband.analyses.response import linear_guess
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.reduced import CondensationBasis

COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5)


def _direct(fl, S, s):
    z = (fl.H - s * s * fl.L + 1j * s * fl.D).tocsc()
    y = spla.splu(z).solve(S.astype(complex))
    return S.T @ y, -(y.T @ ((-2 * s) * (fl.L @ y) + 1j * (fl.D @ y))), y


@pytest.mark.parametrize("rad", ["none", "all"])
def test_reduced_condensation_equals_direct_solve(rad):
    band = BandInAir(radiation=rad, **COARSE)
    fl, S = band.fluid, band.fluid.S.toarray()
    basis = CondensationBasis(fl.H, fl.L, fl.D, S)
    w0 = band.omega_l0
    rng = np.random.default_rng(3)
    # a branch-like sequence: 16 harmonics of frequencies in a band, in random order
    train = np.concatenate([k * np.linspace(0.2, 0.35, 40) * w0 for k in range(1, 17)])
    rng.shuffle(train)
    for s in train:
        basis.condensed(s)
    assert basis.n_factorizations <= 40  # of 640 evaluations
    assert basis.size < fl.n_fluid // 2
    errs_g, errs_dg, res = [], [], []
    for s in rng.uniform(0.2 * w0, 16 * 0.35 * w0, 25):
        g, dg = basis.condensed(s)
        ge, dge, ye = _direct(fl, S, s)
        errs_g.append(np.abs(g - ge).max() / np.abs(ge).max())
        errs_dg.append(np.abs(dg - dge).max() / np.abs(dge).max())
        # the guarantee behind it: the true (not sketched) relative residual is small
        y, _ = basis._reduced(s)
        yy = basis.V @ y
        r = S - (fl.H @ yy - s * s * (fl.L @ yy) + 1j * s * (fl.D @ yy))
        res.append(np.linalg.norm(r) / np.linalg.norm(S))
    print(f"\n{rad}: {basis.n_factorizations} LUs for {basis.n_solves} solves, basis "
          f"{basis.size}; max rel. error G {max(errs_g):.1e}, dG/ds {max(errs_dg):.1e}, "
          f"true residual {max(res):.1e}")
    assert max(errs_g) <= 6e-11  # measured 6.3e-13 (closed box), 1.6e-14 (radiation)
    assert max(errs_dg) <= 2e-10  # measured 1.2e-12, 4.5e-13
    assert max(res) <= 5 * basis.tol


def test_decomposed_reduced_equals_direct_along_forced_response():
    branches = {}
    for solver in ("reduced", "direct"):
        band = BandInAir(formulation="decomposed", radiation="all", force=0.02, damping=0.002,
                         fluid_solver=solver, **COARSE)
        w0 = band.omega_l0
        branches[solver] = cb.forced_response(band, (0.25 * w0, 0.3 * w0), harmonics=3,
                                              report_at=[0.26 * w0, 0.28 * w0])
    a, b = branches["reduced"], branches["direct"]
    assert a.success and b.success
    ua = np.array([p.data["amplitude"] for _, p in a.special() if p.label == "UZ"])
    ub = np.array([p.data["amplitude"] for _, p in b.special() if p.label == "UZ"])
    assert ua.size == 2
    assert np.max(np.abs(ua - ub) / ub) <= 4e-12  # measured 3.6e-14


def _block_matrix(rng, n_r=7, n_b=9, harmonic=True):
    """A random sparse matrix with one real block and two cosine/sine pair blocks."""
    def sprand(m, n, d=0.4):
        return sp.random(m, n, density=d, random_state=rng, format="csr")

    a0 = sprand(n_b, n_b) + 4 * sp.identity(n_b)
    a1, b1 = sprand(n_b, n_b) + 4 * sp.identity(n_b), sprand(n_b, n_b)
    a2, b2 = sprand(n_b, n_b) - 4 * sp.identity(n_b), sprand(n_b, n_b)
    p1 = sp.bmat([[a1, b1], [-b1, a1]]) if harmonic else sprand(2 * n_b, 2 * n_b) + \
        3 * sp.identity(2 * n_b)
    p2 = sp.bmat([[a2, b2], [-b2, a2]])
    app = sp.block_diag([a0, p1, p2])
    n_p = app.shape[0]
    a = sp.bmat([[app, sprand(n_p, n_r, 0.3)], [sprand(n_r, n_p, 0.3), sprand(n_r, n_r, 1.0)]])
    o = n_b
    blocks = [np.arange(n_b), (np.arange(o, o + n_b), np.arange(o + n_b, o + 2 * n_b)),
              (np.arange(o + 2 * n_b, o + 3 * n_b), np.arange(o + 3 * n_b, o + 4 * n_b))]
    return a.tocsr(), blocks


@pytest.mark.parametrize("harmonic", [True, False])
def test_block_schur_solves_and_gives_the_determinant_sign(harmonic):
    rng = np.random.default_rng(5)
    signs = set()
    for _ in range(12):
        a, blocks = _block_matrix(rng, harmonic=harmonic)
        f = BlockSchur(a, blocks)
        b = rng.standard_normal((a.shape[0], 3))
        x = f.solve(b)
        # measured 1.5e-14 and 2.1e-14
        assert np.abs(a @ x - b).max() <= 2e-12 * np.abs(b).max() * np.abs(a).max()
        x0 = f.solve(b[:, 0])  # a vector right-hand side takes the same path
        assert np.abs(x0 - x[:, 0]).max() <= 2e-12 * np.abs(x).max()
        sign = int(np.sign(np.linalg.det(a.toarray())))
        assert f.det_sign == sign
        signs.add(sign)
    assert signs == {-1, 1}  # both signs were exercised


@pytest.mark.parametrize("rad", ["none", "all"])
def test_full_band_block_elimination_equals_plain_lu(rad):
    band = BandInAir(formulation="full", radiation=rad, force=0.02, damping=0.002, **COARSE)
    hb = HarmonicBalance(band, 3)
    blocks = hb.factor_blocks()
    groups = band.linear_dofs()
    assert len(groups) == 4  # the pressures' four symmetry classes
    assert len(blocks) == 4 * 4 and isinstance(blocks[4], tuple)
    w = 0.27 * band.omega_l0
    x = linear_guess(hb, w)
    x = x * (1 + 0.2 * np.random.default_rng(0).standard_normal(x.size))
    ev = hb.evaluate(x, w, jacobian=True)
    rng = np.random.default_rng(1)
    for sign_flip in (1.0, -1.0):
        row = sign_flip * rng.standard_normal(hb.size + 1)
        a = bordered(ev.jac_x, ev.dr_domega, row)
        fb, fp = Factorization(a, blocks), Factorization(a)
        rhs = rng.standard_normal(hb.size + 1)
        xb, xp = fb.solve(rhs), fp.solve(rhs)
        assert np.linalg.norm(xb - xp) <= 3e-12 * np.linalg.norm(xp)  # measured 2.9e-14
        assert fb.det_sign == fp.det_sign
    # a tangent-like bordering row: zero on the pressures the band does not load
    loaded = np.zeros(hb.size + 1, dtype=bool)
    loaded[np.flatnonzero(x)] = True
    loaded[-1] = True
    row = np.where(loaded, rng.standard_normal(hb.size + 1), 0.0)
    a = bordered(ev.jac_x, ev.dr_domega, row)
    schur = BlockSchur(a, blocks)
    kinds = [b["kind"] for b in schur._blocks]
    pair = "pair" if rad == "all" else "pair-real"  # B = omega k D vanishes without radiation
    # blocks: the 4 classes' static blocks, then the 4 classes' pairs of each harmonic; only
    # the band-loaded class (the first of each four) couples and is factorized up front
    assert kinds == ["real", None, None, None] + [pair, None, None, None] * 3
    res = hb.evaluate(linear_guess(hb, w), w).residual
    schur.solve(np.append(res, 0.0))  # a Newton right-hand side: zero on the other classes
    # the sign factorizes the uncoupled static blocks; a plain LU of the matrix agrees
    assert schur.det_sign == Factorization(a).det_sign
    assert [b["kind"] for b in schur._blocks[:4]] == ["real"] * 4
    assert all(b["lu"] is None for i, b in enumerate(schur._blocks[4:]) if i % 4)
    # the nodal pressures of the full formulation are those the decomposed fluid implies
    assert band.nodal_pressure(np.zeros(band.n_dof)).shape == (band.n_fluid,)


def test_linear_dofs_must_be_free_of_nonlinear_forces():
    band = BandInAir(formulation="decomposed", **COARSE)
    assert HarmonicBalance(band, 2).factor_blocks() is None  # no pressure DOFs
    full = BandInAir(formulation="full", **COARSE)
    assert HarmonicBalance(full, 2, sparse=False).factor_blocks() is None  # dense: plain LU


def test_coupling_symmetry_class_gives_the_all_mode_operator():
    import scipy.linalg as sla

    from contband.systems.fluid.band import coupling_class_basis

    band = BandInAir(radiation="all", **COARSE)
    mesh, fl = band.mesh, band.fluid
    for axis in "yz":
        perm = mesh.mirror(axis)
        assert np.array_equal(perm[perm], np.arange(perm.size))  # a reflection
        c = "xyz".index(axis)
        assert np.allclose(mesh.nodes[perm, c], -mesh.nodes[:, c])
    t = coupling_class_basis(mesh, fl)
    assert abs((t.T @ t) - sp.identity(t.shape[1])).max() < 1e-14
    assert t.shape[1] < fl.n_fluid / 3
    # the class modes give the same condensed operator as all modes of the whole fluid
    theta, phi = sla.eigh(fl.H.toarray(), fl.L.toarray())
    th_c, psi = sla.eigh((t.T @ fl.H @ t).toarray(), (t.T @ fl.L @ t).toarray())
    phi_c = t @ psi
    S = fl.S.toarray()

    def g(th, ph, s):
        sig = ph.T @ S
        return sig.T @ np.linalg.solve(np.diag(th - s * s) + 1j * s * (ph.T @ fl.D @ ph), sig)

    for f in (0.3, 1.5, 4.0):
        s = f * band.omega_l0
        ga, gc = g(theta[1:], phi[:, 1:], s), g(th_c, phi_c, s)
        assert np.abs(ga - gc).max() <= 2e-13 * np.abs(ga).max()  # measured 2.2e-15


def test_full_epsilon2_equals_decomposed():
    """epsilon2 of the full model is the structure's, as in a condensed formulation."""
    eps = {}
    for form in ("full", "decomposed"):
        band = BandInAir(formulation=form, radiation="all", force=0.02, damping=0.002,
                         **COARSE)
        w0 = band.omega_l0
        br = cb.forced_response(band, (0.25 * w0, 0.3 * w0), harmonics=3,
                                report_at=[0.27 * w0])
        eps[form] = [p.data["epsilon2"] for _, p in br.special() if p.label == "UZ"]
    assert len(eps["full"]) == 1 and eps["full"][0] > 0.0
    # the two states agree to the solver tolerance, not to rounding (measured 7.7e-12)
    assert abs(eps["full"][0] - eps["decomposed"][0]) <= 1e-9 * eps["decomposed"][0]


def test_block_schur_refuses_coupled_blocks_and_survives_a_singular_block():
    rng = np.random.default_rng(7)
    a, blocks = _block_matrix(rng)
    bad = a.tolil()
    bad[0, 10] = 1.0  # couples the real block to the first pair
    with pytest.raises(ValueError, match="coupled"):
        BlockSchur(bad.tocsr(), blocks)
    # the same block list, shape and number of nonzeros as an accepted matrix: a coupled
    # one is still refused (every matrix is checked, nothing is cached)
    BlockSchur(a, blocks)
    coo = a.tocoo()
    n_b = blocks[0].size
    k = np.flatnonzero((coo.row < n_b) & (coo.col < n_b) & (coo.row != coo.col))[0]
    col = coo.col.copy()
    col[k] = n_b  # from inside the real block to the first pair: coupled, same nnz
    moved = sp.csr_matrix((coo.data, (coo.row, col)), shape=a.shape)
    assert moved.nnz == a.nnz
    with pytest.raises(ValueError, match="coupled"):
        BlockSchur(moved, blocks)
    # a singular block inside a regular matrix (an acoustic resonance of a closed box):
    # the elimination is flagged unreliable and Factorization factorizes the whole matrix
    a = a.tolil()
    a[:n_b, :n_b] = np.diag(np.r_[0.0, np.ones(n_b - 1)])
    a[0, -1] = a[-1, 0] = 1.0  # the border keeps the whole matrix regular
    a = a.tocsr()
    assert not BlockSchur(a, blocks).reliable
    f = Factorization(a, blocks)
    b = rng.standard_normal(a.shape[0])
    assert np.abs(a @ f.solve(b) - b).max() <= 1e-10 * np.abs(b).max()
    assert f.det_sign == int(np.sign(np.linalg.det(a.toarray())))


def test_symmetric_solve_is_checked_refined_and_falls_back_to_pivoting(monkeypatch, caplog):
    import contband._core.linalg as la

    rng = np.random.default_rng(0)
    # indefinite, tiny diagonal: a factorization with diagonal pivots loses everything
    # (measured backward error 0.32), one step of refinement recovers it (5e-17)
    blocks = [sp.csr_matrix([[1e-16 * rng.uniform(1, 2), 1.0], [1.0, 1e-16 * rng.uniform(1, 2)]])
              for _ in range(20)]
    a = sp.block_diag(blocks).tocsc().astype(complex)
    b = rng.standard_normal(40) + 1j * rng.standard_normal(40)
    lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    assert la.backward_error(a, lu.solve(b), b) > 1e-3
    assert la.backward_error(a, la.solve_symmetric(a, b), b) <= 1e-15
    # when refinement does not help, a partially pivoted LU takes over (logged)
    real_splu = spla.splu

    class Bad:
        def __init__(self, lu):
            self.lu = lu

        def solve(self, rhs):
            return self.lu.solve(rhs) * (1 + 1e-3 * rng.standard_normal(rhs.shape))

    def splu(m, **kw):
        lu = real_splu(m, **kw)
        return Bad(lu) if kw.get("options", {}).get("SymmetricMode") else lu

    monkeypatch.setattr(la.spla, "splu", splu)
    with caplog.at_level("INFO", logger="contband"):
        x = la.solve_symmetric(a, b, "the test matrix")
    assert la.backward_error(a, x, b) <= 1e-15 and "partial pivoting" in caplog.text
    monkeypatch.undo()
    # singular: one clear error naming the matrix
    z = a.tolil()
    z[0, :] = 0.0
    z[:, 0] = 0.0
    with pytest.raises(cb.SingularJacobianError, match="the fluid operator at s = 1 is singular"):
        la.solve_symmetric(z.tocsc(), b, "the fluid operator at s = 1")


def test_direct_fluid_solves_are_backward_stable():
    # the symmetric factorizations of the fluid (decomposed, direct solver) pass the check
    # on both sides of the first acoustic modes (measured backward error <= 1.6e-13 on the
    # paper's mesh, closed box; 1e-13 here)
    from contband._core.linalg import backward_error

    band = BandInAir(radiation="none", fluid_solver="direct", **COARSE)
    fl = band.fluid
    for s in np.linspace(0.2, 5.6, 12) * band.omega_l0:
        z = fl.H - s * s * fl.L
        y = spla.splu(z.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True}).solve(fl.S.toarray())
        assert backward_error(z, y, fl.S.toarray()) <= 1e-11
    g_direct = band._condensed(3.0 * band.omega_l0)[0]
    g_reduced = band.with_params(fluid_solver="reduced")._condensed(3.0 * band.omega_l0)[0]
    assert np.abs(g_direct - g_reduced).max() <= 1e-10 * np.abs(g_direct).max()


def test_default_mesh_sizes_quoted_in_the_docs():
    # docs/fluid.md and docs/stability.md: the paper layout has 2872 fluid DOFs at level 1
    # (the paper: 2860), a loaded symmetry class of 676 (the all-modes modal band: 676 modes
    # instead of 2871); the graded default has 3856
    assert BandInAir().n_fluid == 3856
    band = BandInAir(formulation="full", fluid_mesh="paper")
    assert band.n_fluid == 2872 and band.string.n_dof == 22
    assert band._pressure_coordinates()[1] == (676, 676, 760, 760)
    # the coarse test mesh of the suite (6 elements): 388 nodes, 86 loaded
    coarse = BandInAir(formulation="full", **COARSE)
    assert coarse.n_fluid == 388 and coarse._pressure_coordinates()[1][0] == 86
    # "49 198 unknowns at level 1 and H = 8"
    assert HarmonicBalance(band, 8).size == 49198
