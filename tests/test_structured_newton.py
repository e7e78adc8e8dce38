"""The structured Newton step (issue 16, item 4) changes no answer.

* the level-by-level LU of an FE model's HB Jacobian (``BlockTridiagonalLU``, both of its
  eliminations), the block elimination of the band's pressures (``BlockSchur``) and the
  dense LU of condensed models solve like a dense LU and give its determinant sign, on
  the bordered Jacobians a continuer factorizes (forced and free vibration: the latter's
  ``J_x`` is singular);
* a bordering row replaced by Sherman-Morrison (``RowUpdate``) is the matrix with that row;
* chord/Shamanskii correctors (``NewtonOptions.chord``) give the branch of full Newton to
  the Newton tolerance, with the same special points, at fewer factorizations;
* a discrete event that changes twice within one step is located twice.
"""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband._core.banded import BlockTridiagonalLU, LevelPattern
from contband._core.errors import ParameterError
from contband._core.linalg import Factorization, RowUpdate, bordered, factorize
from contband.analyses.problems import Backbone, ForcedResponse
from contband.analyses.response import linear_guess
from contband.continuation._base import Event
from contband.continuation.branch import Point
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems.fluid.band import BandInAir

COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5)


def _state(hb, amplitude, seed=0):
    """Coefficients decaying like 1/k^2: every harmonic populated (a strongly coupled J)."""
    rng = np.random.default_rng(seed)
    k = np.concatenate([[1.0], np.repeat(np.arange(1, hb.n_harmonics + 1), 2)])
    return (amplitude * rng.standard_normal((2 * hb.n_harmonics + 1, hb.n_dof))
            / k[:, None] ** 2).ravel()


def _dense_reference(a, rhs):
    d = a.toarray() if sp.issparse(a) else np.asarray(a)
    return np.linalg.solve(d, rhs), int(np.sign(np.linalg.slogdet(d)[0]))


def _agrees(f, a, rhs, rel=1e-12):
    """Backward stable like a dense LU, the same solution to ``rel``, the same det sign."""
    x0, s0 = _dense_reference(a, rhs)
    x = f.solve(rhs)
    d = a.toarray() if sp.issparse(a) else np.asarray(a)
    eta = np.abs(d @ x - rhs).max() / (np.abs(d).sum(axis=1).max() * np.abs(x).max()
                                       + np.abs(rhs).max())
    assert eta <= 1e-15  # measured 1e-18 .. 3e-17 (dense LU alike)
    assert np.abs(x - x0).max() <= rel * np.abs(x0).max()
    assert f.det_sign == s0
    return s0


@pytest.mark.parametrize("n_elements, h", [(12, 8), (12, 20), (48, 5)])
def test_level_lu_of_the_string_equals_dense_lu(n_elements, h):
    s = cb.VacuumString(velocity=0.5, n_elements=n_elements)
    hb = HarmonicBalance(s, h, sparse=True)
    x = _state(hb, 0.005)
    ev = hb.evaluate(x, 0.8 * s.frequency_scale(), jacobian=True)
    order, levels = hb.factor_order(), hb.factor_levels()
    assert levels.sum() == hb.size and levels.size >= n_elements // 2
    rng = np.random.default_rng(1)
    row = rng.standard_normal(hb.size + 1)
    signs = set()
    for flip in (1.0, -1.0):  # the determinant is linear in the bordering row
        a = bordered(ev.jac_x, ev.dr_domega, flip * row)
        rhs = rng.standard_normal((hb.size + 1, 2))
        f = Factorization(a, order=order, levels=levels)
        assert f.method == "levels"
        signs.add(_agrees(f, a, rhs))  # measured 1e-14 .. 2e-13 relative
        full = np.append(order, hb.size)
        for method in ("block", "pivoted"):
            f = BlockTridiagonalLU(a.tocsr(), full, levels, method)
            _agrees(f, a, rhs)
    assert signs == {-1, 1}


def test_level_lu_of_free_vibration_borders():
    # the backbone's unknowns: the coefficients (levels), the frequency and the EPMC
    # damping (border, with the phase and amplitude rows), then the continuation row
    s = cb.VacuumString(velocity=0.5, n_elements=24)
    hb = HarmonicBalance(s, 10, sparse=True)
    prob = Backbone(hb, s.amplitude_dof(), s.frequency_scale())
    u = np.concatenate([_state(hb, 1.0, seed=2), [0.9 * s.frequency_scale(), 0.0]])
    j_u, j_lam = prob.jacobian(u, np.log(0.005))
    rng = np.random.default_rng(4)
    row = rng.standard_normal(prob.size + 1)
    for flip in (1.0, -1.0):
        a = bordered(j_u, j_lam, flip * row)
        f = factorize(a, prob)
        assert f.method == "levels"
        # condition number 3e9 (a random state, far from a solution): 1.8e-12 measured
        _agrees(f, a, rng.standard_normal(prob.size + 1), rel=1e-10)


def test_level_lu_on_a_backbone_point_where_jx_is_singular():
    # on a solution of the conservative backbone J_x is singular (J_x D x = 0, the phase):
    # the last level is factorized with the border, which makes the matrix regular
    s = cb.VacuumString(velocity=0.5, n_elements=24)
    h = 9
    br = cb.backbone(s, (0.0, 0.004), harmonics=h, max_points=8)
    p = br.points[-1]
    hb = HarmonicBalance(s, h, sparse=True)
    prob = Backbone(hb, s.amplitude_dof(), s.frequency_scale())
    x = np.exp(p.lam) * p.u[:hb.size]
    jx = hb.evaluate(x, p.u[-2], p.u[-1], jacobian=True).jac_x
    dx = (hb._d @ hb.coefficients(x)).ravel()
    assert np.linalg.norm(jx @ dx) <= 1e-8 * abs(jx).max() * np.linalg.norm(dx)
    j_u, j_lam = prob.jacobian(p.u, p.lam)
    a = bordered(j_u, j_lam, p.tangent * prob.scale(p.u) ** 2)
    f = factorize(a, prob)
    assert f.method == "levels"
    _agrees(f, a, np.random.default_rng(5).standard_normal(prob.size + 1), rel=1e-10)


def test_levels_are_block_tridiagonal_for_other_couplings():
    # a chain with tridiagonal damping: one DOF per level; two uncoupled strings: two
    # components one after the other
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "studies/benchmarks/chain.py"
    spec = importlib.util.spec_from_file_location("chain_sn", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    hb = HarmonicBalance(mod.Chain(n=30, damping="stiffness"), 7, sparse=True)
    assert np.all(hb.factor_levels() == 15)  # every DOF a level (ends: one DOF each)
    ev = hb.evaluate(_state(hb, 0.3), 0.15, jacobian=True)
    a = bordered(ev.jac_x, ev.dr_domega, np.ones(hb.size + 1))
    LevelPattern(a.tocsr(), np.append(hb.factor_order(), hb.size), hb.factor_levels())
    f = Factorization(a, order=hb.factor_order(), levels=hb.factor_levels())
    assert f.method == "levels"  # merged into blocks of >= 48 unknowns
    _agrees(f, a, np.random.default_rng(0).standard_normal(hb.size + 1))
    with pytest.raises(ValueError, match="not neighbours"):
        LevelPattern(a.tocsr(), np.arange(hb.size + 1), hb.factor_levels())


def _levels_matrix(n_levels, b, m, seed=0):
    """A random block-tridiagonal matrix on levels of ``b`` unknowns with a border of ``m``."""
    rng = np.random.default_rng(seed)
    n = n_levels * b + m
    a = np.zeros((n, n))
    for k in range(n_levels):
        s, t = slice(k * b, (k + 1) * b), slice((k + 1) * b, (k + 2) * b)
        a[s, s] = rng.standard_normal((b, b)) + 4.0 * np.eye(b)
        if k + 1 < n_levels:
            a[s, t], a[t, s] = rng.standard_normal((2, b, b))
    a[:, n - m:] = rng.standard_normal((n, m))
    a[n - m:, :] = rng.standard_normal((m, n))
    return a


def test_levels_two_apart_are_refused_and_factorized_otherwise():
    a = _levels_matrix(8, 6, 2)
    a[3, 2 * 6 + 1] = 0.7  # level 0 coupled to level 2
    csr = sp.csr_matrix(a)
    with pytest.raises(ValueError, match="not neighbours"):
        LevelPattern(csr, np.arange(a.shape[0]), [6] * 8)
    f = Factorization(csr, order=np.arange(a.shape[0]), levels=[6] * 8)
    assert f.method != "levels"
    _agrees(f, csr, np.random.default_rng(1).standard_normal(a.shape[0]))


def test_a_growing_block_lu_gives_way_to_the_pivoted_elimination():
    # a nearly singular first pivot: the block LU's Schur complements grow by 1.5e5, its
    # backward error is 2.6e-12; partial pivoting over two levels keeps it at 7.7e-17
    a = _levels_matrix(8, 6, 2)
    a[0, :6] *= 1e-6
    csr = sp.csr_matrix(a)
    f = BlockTridiagonalLU(csr, np.arange(a.shape[0]), [6] * 8)
    _agrees(f, csr, np.random.default_rng(2).standard_normal(a.shape[0]))


@pytest.mark.parametrize("formulation", ["full", "decomposed", "modal"])
def test_band_formulations_factorize_like_dense_lu(formulation):
    band = BandInAir(formulation=formulation, force=0.02, damping=0.002, **COARSE)
    hb = HarmonicBalance(band, 3)
    w = 0.27 * band.omega_l0
    x = linear_guess(hb, w) * (1 + 0.2 * np.random.default_rng(0).standard_normal(hb.size))
    ev = hb.evaluate(x, w, jacobian=True)
    prob = ForcedResponse(hb, 1.0, w)
    rng = np.random.default_rng(1)
    row = rng.standard_normal(hb.size + 1)
    for flip in (1.0, -1.0):
        a = bordered(ev.jac_x, ev.dr_domega, flip * row)
        f = factorize(a, prob)
        assert f.method == ("schur" if formulation == "full" else "dense")
        _agrees(f, a, rng.standard_normal(hb.size + 1), rel=1e-11)  # measured 3e-14


def test_duffing_stays_dense():
    hb = HarmonicBalance(cb.Duffing(c=0.1, k3=1.0, force=0.1), 7)
    prob = ForcedResponse(hb, 1.0, 1.0)
    ev = hb.evaluate(_state(hb, 0.5), 1.3, jacobian=True)
    a = bordered(ev.jac_x, ev.dr_domega, np.random.default_rng(2).standard_normal(16))
    f = factorize(a, prob)
    assert f.method == "dense"
    _agrees(f, a, np.arange(16.0))


@pytest.mark.parametrize("kind", ["dense", "levels"])
def test_row_update_is_the_matrix_with_the_new_row(kind):
    s = cb.VacuumString(velocity=0.5)
    hb = HarmonicBalance(s, 12, sparse=kind == "levels")
    ev = hb.evaluate(_state(hb, 0.005), 0.8 * s.frequency_scale(), jacobian=True)
    rng = np.random.default_rng(3)
    r0, r1 = rng.standard_normal((2, hb.size + 1))
    a0, a1 = (bordered(ev.jac_x, ev.dr_domega, r) for r in (r0, r1))
    f0 = Factorization(a0, order=hb.factor_order(), levels=hb.factor_levels())
    e = np.zeros(hb.size + 1)
    e[-1] = 1.0
    upd = RowUpdate(f0, f0.solve(e), r1)
    _agrees(upd, a1, rng.standard_normal((hb.size + 1, 2)), rel=1e-11)
    upd = RowUpdate(f0, f0.solve(e), -r1)  # the determinant changes sign with the row
    _agrees(upd, bordered(ev.jac_x, ev.dr_domega, -r1), e, rel=1e-11)


def test_newton_options_are_checked():
    with pytest.raises(ParameterError, match="max_contraction"):
        cb.NewtonOptions(max_contraction=1.0)
    with pytest.raises(ParameterError, match="chord"):
        cb.NewtonOptions(chord="yes")
    # the default: chord steps where a factorization costs more than a chord iteration
    assert not cb.NewtonOptions().chord_for(99) and cb.NewtonOptions().chord_for(100)
    assert cb.NewtonOptions(chord=True).chord_for(10)


def _on_branch(hb, p, rel):
    """A Newton correction (normal to the branch, dense LU) moves the point by <= ``rel``."""
    ev = hb.evaluate(p.u, p.lam, jacobian=True)
    j = ev.jac_x.toarray() if sp.issparse(ev.jac_x) else ev.jac_x
    a = bordered(j, ev.dr_domega, p.tangent)
    dz = np.linalg.solve(a, -np.append(ev.residual, 0.0))
    return np.linalg.norm(dz) <= rel * np.linalg.norm(np.append(p.u, p.lam))


@pytest.mark.parametrize("system, h, rng_", [
    (cb.Duffing(c=0.1, k3=1.0, force=0.1), 7, (0.5, 2.5)),
    (cb.VacuumString(velocity=0.5, force=2.0, damping=0.5), 6, (0.7, 1.1)),
])
def test_chord_branch_equals_the_newton_branch(system, h, rng_):
    w0 = system.frequency_scale()
    w = (rng_[0] * w0, rng_[1] * w0)
    newton = cb.forced_response(system, w, harmonics=h, newton=cb.NewtonOptions(chord=False))
    chord = cb.forced_response(system, w, harmonics=h, newton=cb.NewtonOptions(chord=True))
    hb = HarmonicBalance(system, h)
    # every point of the chord branch is on the curve to the Newton tolerance (measured:
    # a Newton correction moves it by 8e-16 relative) ...
    assert all(_on_branch(hb, p, 1e-13) for p in chord.points)
    # ... the same special points, located alike (measured: frequencies to 2.4e-13, the
    # amplitudes, first-order sensitive at a fold, to 1.1e-10)
    sn, sc = newton.special(), chord.special()
    assert [p.label for _, p in sn] == [p.label for _, p in sc]
    for (_, a), (_, b) in zip(sn, sc):
        assert b.lam == pytest.approx(a.lam, rel=2e-11)
        assert b.data["amplitude"] == pytest.approx(a.data["amplitude"], rel=1e-8)
    # ... the same points (the step control decides alike) at fewer factorizations
    # (measured 0.57 and 0.65 of Newton's)
    assert len(chord) == len(newton)
    assert chord.settings["counters"]["n_factorizations"] < \
        0.75 * newton.settings["counters"]["n_factorizations"]


class _Line:
    """R(u, lam) = u - lam: a straight branch, for the event machinery alone."""

    size = 1

    def residual(self, u, lam):
        return np.asarray(u) - lam

    def jacobian(self, u, lam):
        return np.eye(1), np.array([-1.0])

    def scale(self, u):
        return np.ones(2)


@pytest.mark.parametrize("second, expected", [(0.53, ["A", "B"]), (0.5005, ["A"])])
def test_a_discrete_event_changing_twice_in_one_step_is_located_twice(second, expected):
    def count(p: Point) -> float:
        return 0.0 if p.lam < 0.5 else (1.0 if p.lam < second else 2.0)

    event = Event("X", count, discrete=True,
                  classify=lambda p: "A" if count(p) == 1.0 else "B")
    step = cb.StepOptions(ds=0.1, ds_min=1e-6, ds_max=0.1, max_points=3)
    cont = PseudoArclength(step=step, events=[event])
    br = cont.run(_Line(), np.array([0.42]), 0.42)
    labels = [p.label for p in br.points if p.label]
    # both changes lie in the step 0.42 -> 0.56; a second one within 5 % of the step of
    # the first is the count settling at it, not a new point
    assert labels == expected
    located = [p.lam for p in br.points if p.label]
    assert located[0] == pytest.approx(0.5, abs=1e-8)
    if len(located) > 1:
        assert located[1] == pytest.approx(second, abs=1e-8)


def test_plan_union_equals_numpy_unique():
    """The sparse plan's pattern and positions (jacobian_assembly._union) are np.unique's."""
    from contband.discretizations.jacobian_assembly import _union

    rng = np.random.default_rng(3)
    for trial in range(30):
        parts = []
        for _ in range(6):
            k = rng.integers(0, 10**6, int(rng.integers(0, 400))).astype(np.int64)
            parts.append(np.sort(k) if trial % 2 else k)  # sorted and unsorted parts
        parts.append(parts[0][::-1].copy())  # duplicates across parts
        pattern, inv = _union(parts)
        ref, ref_inv = np.unique(np.concatenate(parts), return_inverse=True)
        np.testing.assert_array_equal(pattern, ref)
        edges = np.cumsum([0] + [p.size for p in parts])
        for a, b, i in zip(edges[:-1], edges[1:], inv):
            np.testing.assert_array_equal(i, ref_inv[a:b])


def test_bordered_zero_slot_and_shared_pattern():
    """A bordered matrix equals bmat's, holds a zero after its values, and its pattern is
    recognised by address when the Jacobian's index arrays are read-only."""
    from contband._core.bordered import _BorderedPattern, zero_slot

    rng = np.random.default_rng(4)
    j = sp.random(40, 40, density=0.2, random_state=5, format="csr") + sp.eye(40)
    j = sp.csr_matrix(j)
    for a in (j.indices, j.indptr):
        a.flags.writeable = False
    col, row = rng.standard_normal(40), rng.standard_normal(41)
    a = bordered(j, col, row)
    ref = sp.bmat([[j, col[:, None]], [row[None, :40], row[None, 40:]]]).toarray()
    np.testing.assert_array_equal(a.toarray(), ref)
    slot = zero_slot(a)
    assert slot is not None and slot[-1] == 0.0 and np.shares_memory(slot, a.data)
    np.testing.assert_array_equal(slot[:-1], a.data)
    assert zero_slot(sp.csr_matrix(ref)) is None  # a matrix built otherwise has none
    # the same read-only arrays again: the cached pattern, without a comparison
    j2 = sp.csr_matrix((2.0 * j.data, j.indices, j.indptr), shape=j.shape)
    assert _BorderedPattern.of(j2, 1) is _BorderedPattern.of(j, 1)
    np.testing.assert_array_equal(bordered(j2, col, row).toarray()[:40, :40],
                                  2.0 * j.toarray())
