"""The static added mass's solve: symmetry-class reduction and nested-dissection order.

Reference: the solve as it was before both (one node grounded, SuperLU on the whole
matrix in its default COLAMD order with partial pivoting), which is exact in exact
arithmetic; the two agree to rounding (measured 1e-15 .. 5e-13 relative).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband.systems.fluid import BoxMesh, assemble, static_added_mass
from contband.systems.fluid.acoustic import _static_system, parity_basis
from contband.systems.fluid.ordering import nested_dissection

RHO = 1.2


def _reference(m, mesh, release=()):
    """``rho S^T H^+ S`` the plain way: ground node 0 (or the p = 0 faces), default LU."""
    fixed = np.zeros(m.n_fluid, dtype=bool)
    for f in release:
        fixed[mesh.boundary_faces(f).ravel()] = True
    if not fixed.any():
        fixed[0] = True
    free = np.flatnonzero(~fixed)
    rhs = m.S[free].toarray()
    ma = RHO * rhs.T @ spla.splu(m.H[free][:, free].tocsc()).solve(rhs)
    return 0.5 * (ma + ma.T)


def _mesh(half, **kw):
    return BoxMesh(nx_band=6, n_string_elements=3, ny_band=2, nx_margin=2, ny_margin=2, nz=3,
                   grading=2.5, symmetric_half=half, **kw)


@pytest.mark.parametrize("half", [False, True])
@pytest.mark.parametrize("release, mirrors", [
    ((), ("z", "y")),              # rigid walls: the load's class, H_c regular
    (("z-", "z+"), ("z", "y")),    # symmetric p = 0 faces: their orbits dropped
    (("z+",), ("y",)),             # p = 0 above only: no z mirror, the y class alone
    (("y+",), ("z",)),             # p = 0 on one side: no y mirror
    (("z+", "y+"), ()),            # neither: the whole field
])
def test_class_solve_matches_plain_solve(half, release, mirrors):
    mesh = _mesh(half)
    m = assemble(mesh, 340.0)
    fixed = np.zeros(m.n_fluid, dtype=bool)
    for f in release:
        fixed[mesh.boundary_faces(f).ravel()] = True
    h, rhs, ijk = _static_system(mesh, m.H, m.S, fixed)
    # the class's dimension is the trace of its projector prod (I + s P) / 2 on the free
    # nodes (tr P = the nodes a mirror fixes), less a grounded node
    perms = {"z": (mesh.mirror("z"), -1.0), "y": (mesh.mirror("y"), 1.0)}
    used = [perms[a] for a in mirrors if perms[a][0] is not None]
    idx = np.arange(m.n_fluid)
    free = ~fixed
    if len(used) == 2:
        (pz, sz), (py, sy) = used
        dim = (free.sum() + sz * (free & (pz == idx)).sum() + sy * (free & (py == idx)).sum()
               + sz * sy * (free & (pz[py] == idx)).sum()) / 4
    elif len(used) == 1:
        (pa, sa), = used
        dim = (free.sum() + sa * (free & (pa == idx)).sum()) / 2
    else:
        dim = free.sum()
    dim -= not fixed.any() and all(sa > 0 for _, sa in used)
    assert h.shape[0] == dim
    assert rhs.shape == (h.shape[0], m.S.shape[1]) and ijk.shape == (h.shape[0], 3)
    np.linalg.cholesky(h.toarray())  # SPD (odd class or grounded): no pivoting needed
    ma = static_added_mass(m, mesh, RHO, release)
    ref = _reference(m, mesh, release)
    assert abs(ma - ref).max() < 1e-12 * abs(ref).max()
    assert np.array_equal(ma, ma.T)


def test_load_outside_the_class_is_not_reduced():
    """A load without the odd symmetry (one face of the slit only) keeps the whole field."""
    mesh = _mesh(True)
    m = assemble(mesh, 340.0)
    quads, normal = mesh.band_faces("upper")
    from contband.systems.fluid.acoustic import quad_mass, string_interpolation
    s = (normal[2] * (quad_mass(mesh.nodes, quads) @ string_interpolation(mesh))).tocsr()
    h, rhs, _ = _static_system(mesh, m.H, s, np.zeros(m.n_fluid, dtype=bool))
    assert h.shape[0] == m.n_fluid - 1  # node 0 grounded, nothing else
    assert np.array_equal(rhs, s[1:].toarray())


def test_parity_basis_orthonormal_and_in_class():
    mesh = _mesh(False)
    pz, py = mesh.mirror("z"), mesh.mirror("y")
    t, reps = parity_basis([(pz, -1.0), (py, 1.0)])
    g = (t.T @ t).toarray()
    assert abs(g - np.eye(g.shape[0])).max() < 1e-14
    assert abs(t[pz] + t).max() < 1e-15 and abs(t[py] - t).max() < 1e-15
    assert np.all(np.diff(reps) > 0)
    # every representative is the smallest node of its orbit, and carries the column
    assert np.all(reps <= pz[reps]) and np.all(reps <= py[reps])
    assert np.all(np.abs(t[reps].toarray()).max(axis=1) > 0)


@pytest.mark.parametrize("shape", [(1,), (7,), (5, 9), (6, 5, 11), (13, 3, 4)])
def test_nested_dissection_is_a_permutation_with_separators(shape):
    ijk = np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"),
                   axis=-1).reshape(-1, len(shape))
    ijk = np.concatenate((ijk, ijk[::3]))  # repeated indices (slit copies)
    order = nested_dissection(ijk, leaf=4)
    assert np.array_equal(np.sort(order), np.arange(ijk.shape[0]))
    assert nested_dissection(np.zeros((0, 3), dtype=int)).size == 0


def test_nested_dissection_reduces_fill():
    """The air box's Laplacian (27-point): fewer LU nonzeros than SuperLU's own orders."""
    mesh = BoxMesh(nx_band=12, n_string_elements=12, ny_band=4, nx_margin=3, ny_margin=4,
                   nz=5, slit_y_edges=False)
    m = assemble(mesh, 340.0)
    h = m.H[1:][:, 1:].tocsc()
    order = nested_dissection(mesh.node_ijk[1:])
    sym = dict(diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    nd = spla.splu(h[order][:, order].tocsc(), permc_spec="NATURAL", **sym)
    mmd = spla.splu(h, permc_spec="MMD_AT_PLUS_A", **sym)
    colamd = spla.splu(h)
    fill = {k: lu.L.nnz + lu.U.nnz for k, lu in (("nd", nd), ("mmd", mmd), ("colamd", colamd))}
    # measured 0.79 and 0.73 of them here (0.56 and 0.37 at graded level 3's class)
    assert fill["nd"] < 0.9 * min(fill["mmd"], fill["colamd"]), fill
    b = np.arange(h.shape[0], dtype=float) % 7
    x = np.empty_like(b)
    x[order] = nd.solve(b[order])
    assert np.linalg.norm(h @ x - b) < 1e-10 * np.linalg.norm(b)
    assert sp.issparse(h)


def test_added_mass_has_the_same_bits_in_every_run():
    """The per-geometry cache (process-wide) holds a value that no run history changes:
    recomputed, or computed inside a fresh run (as a reproduce section), the same bits."""
    from contband._core import scope
    from contband.systems.fluid.band import BandInAir
    from contband.systems.fluid.domain import fluid_domain, unit_added_mass

    band = BandInAir(mesh_level=0, half_model="yes", slit_edges="single", z_extent=0.3)
    first = band.static_added_mass()
    unit_added_mass.cache_clear()
    with scope.run(fresh=True):
        again = BandInAir(mesh_level=0, half_model="yes", slit_edges="single",
                          z_extent=0.3).static_added_mass()
    mesh, fl = fluid_domain(*band._key)
    direct = static_added_mass(fl, mesh, 1.0) * mesh.symmetry_factor * band.p["air_density"]
    idx = np.asarray(band.string.w_dofs)[fl.string_nodes - 1]
    assert np.array_equal(first, again)
    assert np.array_equal(first[np.ix_(idx, idx)], direct)


@pytest.mark.parametrize("kw", [dict(mesh_level=1), dict(mesh_level=1, half_model="yes"),
                                dict(mesh_level=1, fluid_mesh="paper", slit_edges="single")])
def test_band_added_mass_factorizes_only_the_loaded_class(kw, monkeypatch):
    """The speed of the band's added mass rests on the class reduction: the one LU it
    makes has a quarter (a half in a half model) of the pressures, not all of them."""
    import contband.systems.fluid.acoustic as acoustic
    from contband.systems.fluid.band import BandInAir
    from contband.systems.fluid.domain import fluid_domain

    band = BandInAir(**kw)
    mesh, fl = fluid_domain(*band._key)
    sizes = []
    real = acoustic.spla.splu
    monkeypatch.setattr(acoustic.spla, "splu", lambda a, **o: sizes.append(a.shape[0])
                        or real(a, **o))
    static_added_mass(fl, mesh, 1.0)
    share = 0.5 if mesh.symmetric_half else 0.25
    assert len(sizes) == 1 and abs(sizes[0] / fl.n_fluid - share) < 0.03, sizes
