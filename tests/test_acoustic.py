"""Acoustic air domain: mesh conventions, exact integral identities, added-mass physics."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from contband._core.errors import ParameterError
from contband.systems.fluid import (
    FACE_NAMES,
    BoxMesh,
    assemble,
    quad_mass,
    static_added_mass,
    string_interpolation,
)

C = 340.0
RHO = 1.2


@pytest.fixture(scope="module")
def default():
    mesh = BoxMesh()
    return mesh, assemble(mesh, C, "all")


@pytest.fixture(scope="module")
def small_half():
    mesh = BoxMesh(nx_band=4, n_string_elements=2, ny_band=2, nx_margin=2, ny_margin=2, nz=2,
                   grading=2.5, symmetric_half=True)
    return mesh, assemble(mesh, C, "all")


# --------------------------------------------------------------------------- mesh
def test_default_and_refined_sizes():
    mesh = BoxMesh()
    # (12 + 2*3 + 1) x (1 + 2*4 + 1) x (2*7 + 1) grid nodes + 11 x 2 doubled slit nodes
    assert mesh.shape == (18, 9, 14)
    assert mesh.n_doubled == 22
    assert mesh.n_nodes == 19 * 10 * 15 + 22 == 2872  # [KL09] §4.2: 2860
    ref = BoxMesh.refined()
    assert ref.n_nodes == 37 * 19 * 29 + 23 * 3 == 20456
    assert ref.refinement == 2
    assert BoxMesh.refined(nz=10).nz == 10


def test_grid_geometry_and_grading():
    mesh = BoxMesh()
    assert mesh.x[0] == pytest.approx(-0.5) and mesh.x[-1] == pytest.approx(2.9)
    assert mesh.y[0] == pytest.approx(-0.735) and mesh.y[-1] == pytest.approx(0.735)
    assert mesh.z[0] == pytest.approx(-1.0) and mesh.z[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(mesh.x[3:16], np.linspace(0, 2.4, 13), atol=1e-14)
    dz = np.diff(mesh.z[mesh.nz:])  # above the band: grows away from it
    assert np.all(np.diff(dz) > 0)
    assert dz[-1] / dz[0] == pytest.approx(3.0)
    np.testing.assert_allclose(np.diff(mesh.z[: mesh.nz + 1]), dz[::-1])
    # string nodes are fluid nodes
    assert np.all(np.isin(np.round(mesh.string_x, 12), np.round(mesh.x, 12)))


@pytest.mark.parametrize("kw", [{}, {"slit_x_ends": True}, {"slit_y_edges": False, "ny_band": 3},
                                {"symmetric_half": True, "ny_band": 2}])
def test_slit_connectivity_never_mixes_copies(kw):
    mesh = BoxMesh(**kw)
    n_grid = mesh.upper_copy.size
    lower_of_doubled = np.zeros(mesh.n_nodes, dtype=bool)
    lower_of_doubled[np.flatnonzero(mesh.upper_copy >= 0)] = True
    above = mesh.hex_ijk[:, 2] >= mesh.nz
    assert not lower_of_doubled[mesh.hexes[above]].any()
    assert not mesh.is_upper_copy[mesh.hexes[~above]].any()
    # every node is used; both copies sit at the same point on z = 0
    assert np.unique(mesh.hexes).size == mesh.n_nodes
    lo = np.flatnonzero(mesh.upper_copy >= 0)
    up = mesh.upper_copy[lo]
    assert np.all(up >= n_grid)
    np.testing.assert_array_equal(mesh.nodes[lo], mesh.nodes[up])
    assert np.all(mesh.nodes[lo, 2] == 0.0)
    # no coupling between the two copies in H or L
    mats = assemble(mesh, C)
    assert np.all(np.asarray(mats.H[lo, up]).ravel() == 0)
    assert np.all(np.asarray(mats.L[lo, up]).ravel() == 0)


def test_which_nodes_are_doubled():
    def doubled_points(**kw):
        m = BoxMesh(**kw)
        return m, m.nodes[m.is_upper_copy]

    m, pts = doubled_points()
    assert pts[:, 0].min() > 0 and pts[:, 0].max() < m.length  # supports single
    assert np.allclose(np.abs(pts[:, 1]), m.width / 2)  # ny_band = 1: only the edges
    m, pts = doubled_points(slit_x_ends=True)
    assert m.n_doubled == 13 * 2
    m, pts = doubled_points(slit_y_edges=False, ny_band=3)
    assert m.n_doubled == 11 * 2 and np.all(np.abs(pts[:, 1]) < m.width / 2)
    m, pts = doubled_points(symmetric_half=True, ny_band=2)
    assert m.n_doubled == 11 * 3 and pts[:, 1].min() == 0.0


@pytest.mark.parametrize("half", [False, True])
def test_face_orientation(half):
    mesh = BoxMesh(nx_band=4, n_string_elements=2, ny_band=2, nx_margin=1, ny_margin=2, nz=2,
                   symmetric_half=half)

    def normals(quads):
        x = mesh.nodes[quads]
        n = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    for f in FACE_NAMES:
        q = mesh.boundary_faces(f)
        np.testing.assert_allclose(normals(q), np.tile(mesh.outward_normal(f), (len(q), 1)),
                                   atol=1e-14)
        axis = "xyz".index(f[0])
        coord = mesh.nodes[q, axis]
        assert np.ptp(coord) == 0.0
    for side, nz in (("upper", -1.0), ("lower", 1.0)):
        faces = mesh.band_faces(side)
        assert faces.normal[2] == nz
        np.testing.assert_allclose(normals(faces.quads)[:, 2], nz)
        lower_of_doubled = np.isin(faces.quads, np.flatnonzero(mesh.upper_copy >= 0))
        wrong = lower_of_doubled if side == "upper" else mesh.is_upper_copy[faces.quads]
        assert not wrong.any()


def test_invalid_parameters():
    with pytest.raises(ParameterError, match="multiple of n_string_elements"):
        BoxMesh(nx_band=10)
    with pytest.raises(ParameterError, match="nx_margin"):
        BoxMesh(x_margin=0.0)
    with pytest.raises(ParameterError, match="grading"):
        BoxMesh(grading=0.5)
    with pytest.raises(ParameterError, match="width"):
        BoxMesh(width=-1.0)
    with pytest.raises(ParameterError, match="nz"):
        BoxMesh(nz=0)
    mesh = BoxMesh(symmetric_half=True)
    with pytest.raises(ParameterError, match="symmetry plane"):
        assemble(mesh, C, ("y-",))
    with pytest.raises(ParameterError, match="face"):
        assemble(mesh, C, ("top",))
    with pytest.raises(ParameterError, match="sound_speed"):
        assemble(mesh, 0.0)


# --------------------------------------------------------------------------- L, H, D
@pytest.mark.parametrize("fixture", ["default", "small_half"])
def test_symmetry_null_space_volume_area(fixture, request):
    mesh, m = request.getfixturevalue(fixture)
    for a in (m.L, m.H, m.D):
        assert abs(a - a.T).max() <= 1e-14 * abs(a).max()
    ones = np.ones(mesh.n_nodes)
    assert np.abs(m.H @ ones).max() < 1e-13 * abs(m.H).max()
    assert m.L.sum() * C**2 == pytest.approx(mesh.volume, rel=1e-13)
    area = sum(mesh.face_area(f) for f in m.radiating_faces)
    assert m.D.sum() * C == pytest.approx(area, rel=1e-13)
    if mesh.symmetric_half:
        assert "y-" not in m.radiating_faces and len(m.radiating_faces) == 5


def test_radiating_face_subsets(default):
    mesh, _ = default
    for faces in (("z+",), ("x-", "y+"), ("x-", "x+", "y-", "y+", "z-", "z+")):
        m = assemble(mesh, C, faces)
        assert m.D.sum() * C == pytest.approx(sum(mesh.face_area(f) for f in faces), rel=1e-13)
    assert assemble(mesh, C).D.nnz == 0


def test_H_positive_semidefinite_with_one_dimensional_null_space(small_half):
    mesh, m = small_half
    ev = np.linalg.eigvalsh(m.H.toarray())
    assert ev[0] > -1e-13 * ev[-1]
    assert abs(ev[0]) < 1e-13 * ev[-1]
    assert ev[1] > 1e-6 * ev[-1]  # connected domain: only the constants
    evl = np.linalg.eigvalsh(m.L.toarray())
    assert evl[0] > 0


@pytest.mark.parametrize(
    "mesh",
    [BoxMesh(), BoxMesh(grading=7.0, slit_x_ends=True),
     BoxMesh(nx_band=4, n_string_elements=2, ny_band=2, nx_margin=2, ny_margin=2, nz=3,
             grading=4.0, symmetric_half=True)],
)
def test_patch_linear_pressure(mesh):
    """Trilinear elements reproduce a linear field exactly, also across the slit."""
    g = np.array([0.3, -1.2, 2.0])
    p = mesh.nodes @ g + 0.7
    m = assemble(mesh, C)
    assert p @ (m.H @ p) == pytest.approx(g @ g * mesh.volume, rel=1e-12)
    # int p dV and int p^2 dV (2x2x2 Gauss is exact for these polynomials)
    lo = np.array([mesh.x[0], mesh.y[0], mesh.z[0]])
    hi = np.array([mesh.x[-1], mesh.y[-1], mesh.z[-1]])
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    pm = g @ mid + 0.7
    int_p = pm * mesh.volume
    int_p2 = mesh.volume * (pm**2 + np.sum((g * half) ** 2) / 3.0)
    lc2 = m.L * C**2
    assert np.ones(mesh.n_nodes) @ (lc2 @ p) == pytest.approx(int_p, rel=1e-12)
    assert p @ (lc2 @ p) == pytest.approx(int_p2, rel=1e-12)
    # H p is the boundary flux int N dp/dn dA over the outer faces and both slit faces
    ones = np.ones(mesh.n_nodes)
    flux = sum((g @ mesh.outward_normal(f)) * (quad_mass(mesh.nodes, mesh.boundary_faces(f))
                                              @ ones) for f in FACE_NAMES)
    # plane z = 0: faces of the layers above (normal -z) and below (+z); where both
    # layers share the nodes the two contributions cancel, so what remains is the slit
    # (band faces plus the margin faces touching doubled edge nodes).
    k = mesh.hex_ijk[:, 2]
    up = mesh.hexes[k == mesh.nz][:, [0, 3, 2, 1]]
    lo = mesh.hexes[k == mesh.nz - 1][:, [4, 5, 6, 7]]
    flux = flux + g[2] * ((quad_mass(mesh.nodes, lo) - quad_mass(mesh.nodes, up)) @ ones)
    np.testing.assert_allclose(m.H @ p, flux, rtol=0, atol=1e-13)
    inner = np.abs(flux) == 0
    assert inner.sum() > 0 and np.abs((m.H @ p)[inner]).max() < 1e-13


# --------------------------------------------------------------------------- S
@pytest.mark.parametrize("kw", [{}, {"slit_x_ends": True}, {"nx_band": 24, "ny_band": 2}])
def test_coupling_totals(kw):
    mesh = BoxMesh(**kw)
    m = assemble(mesh, C)
    n_el, b, L = mesh.n_string_elements, mesh.width, mesh.length
    expected = b * L * (1.0 - 1.0 / n_el)  # sum over interior nodes of int hat dA
    assert m.S.shape == (mesh.n_nodes, n_el - 1)
    np.testing.assert_array_equal(m.string_nodes, np.arange(1, n_el))
    # S^T 1 = 0: the two sides carry opposite normals (a uniform pressure gives no load)
    assert np.abs(m.S.sum(axis=0)).max() < 1e-15
    p = string_interpolation(mesh)
    for side, sign in (("upper", -1.0), ("lower", 1.0)):
        faces = mesh.band_faces(side)
        s_side = faces.normal[2] * (quad_mass(mesh.nodes, faces.quads) @ p)
        assert s_side.sum() == pytest.approx(sign * expected, rel=1e-13)
        # each string node: b * h
        np.testing.assert_allclose(s_side.sum(axis=0), sign * b * L / n_el, rtol=1e-13)
    if mesh.slit_x_ends:  # all band nodes of the upper face are upper copies
        assert m.S[mesh.is_upper_copy].sum() == pytest.approx(-expected, rel=1e-13)


def test_coupling_load_sign():
    """Pressure above the band pushes it down: S^T p = int hat (p_below - p_above) dA.

    With ``slit_x_ends`` every band node is doubled, so a field jumping from 0 below to
    1 above is representable over the whole band (with single support nodes the jump
    ramps down in the end elements).
    """
    mesh = BoxMesh(slit_x_ends=True)
    m = assemble(mesh, C)
    above = mesh.is_upper_copy | (mesh.nodes[:, 2] > 0)
    h = mesh.length / mesh.n_string_elements
    load = m.S.T @ above.astype(float)  # p = 1 above (and on the upper copies), 0 below
    np.testing.assert_allclose(load, -mesh.width * h, rtol=1e-13)
    below = ~above & (mesh.nodes[:, 2] <= 0)
    np.testing.assert_allclose(m.S.T @ below.astype(float), mesh.width * h, rtol=1e-13)


def test_coupling_scatter_and_supports(default):
    mesh, m = default
    s_full = m.coupling(2 * np.arange(11) + 1, 22)  # (u, w) at the 11 interior nodes
    assert s_full.shape == (mesh.n_nodes, 22)
    assert abs(s_full[:, 0::2]).max() == 0.0
    assert abs(s_full[:, 1::2] - m.S).max() == 0.0
    with pytest.raises(ParameterError):
        m.coupling(np.arange(10), 22)
    ms = assemble(mesh, C, include_supports=True)
    assert ms.S.shape[1] == 13
    assert abs(ms.S[:, 1:-1] - m.S).max() < 1e-16
    assert sp.issparse(ms.S)


# --------------------------------------------------------------------------- added mass
def _strip_mesh(level, edges_doubled, extent=2.0):
    """Quasi-2-D slab: one element along x between mirror planes (x faces rigid, no
    margin, slit through the x faces), so the plate is infinitely long."""
    return BoxMesh(length=0.1, width=0.47, x_margin=0.0, nx_margin=0, nx_band=1,
                   n_string_elements=1, y_margin=extent, z_extent=extent, ny_band=2 * level,
                   ny_margin=6 * level, nz=6 * level, grading=8.0, slit_x_ends=True,
                   slit_y_edges=edges_doubled, symmetric_half=True)


def _added_mass_per_length(mesh, release):
    m = assemble(mesh, C, include_supports=True)
    w = np.ones(m.S.shape[1])  # rigid translation
    ma = w @ static_added_mass(m, mesh, RHO, release) @ w
    return ma * mesh.symmetry_factor / mesh.length


def test_added_mass_strip_theory_converges():
    """Rigid strip translating broadside: FE added mass -> rho pi b^2 / 4 per length.

    Setting: quasi-2-D slab (x faces are mirror planes), half model, square box of
    half-size R = 2 m = 8.5 b around the b = 0.47 m strip, nested-in-spirit meshes with
    h_band = b / (4 level) for level = 2, 4, 8.

    What to expect:
    * exact slit geometry (single edge nodes): the conforming Galerkin energy
      underestimates the box value, and with a pressure-release box (p = 0, Dirichlet)
      the box value itself is below the infinite-domain one -> every Dirichlet value is
      a rigorous lower bound of rho pi b^2/4; with rigid walls (Neumann) the box value is
      above it (Kelvin's minimum-energy theorem), by O((b/R)^2) ~ 0.5 %;
    * the edge singularity (p ~ r^1/2) limits convergence to O(h): errors about halve
      per level, so Richardson extrapolation with rate 1 removes most of it;
    * Neumann and Dirichlet box errors are of opposite sign and equal at leading order
      (image dipoles), so their mean cancels the truncation to O((b/R)^4).
    Observed: N = 0.9078, 0.9570, 0.9812; D = 0.8991, 0.9473, 0.9710 (x rho pi b^2/4);
    extrapolated N = 1.0054, D = 0.9947, mean 1.0000. The doubled-edge variant (the
    default mesh convention) overestimates (1.20, 1.12, 1.07) and converges from above.
    """
    ref = RHO * np.pi * 0.47**2 / 4
    release = ("y+", "z-", "z+")
    neu = np.array([_added_mass_per_length(_strip_mesh(k, False), ()) for k in (2, 4, 8)]) / ref
    dir_ = np.array([_added_mass_per_length(_strip_mesh(k, False), release)
                     for k in (2, 4, 8)]) / ref
    assert np.all(np.diff(neu) > 0) and np.all(np.diff(dir_) > 0)
    assert np.all(dir_ < neu) and np.all(dir_ < 1.0)  # rigorous lower bounds
    for seq in (neu, dir_):  # O(h): successive increments shrink by ~2
        inc = np.diff(seq)
        assert 1.6 < inc[0] / inc[1] < 2.6
    ext_n, ext_d = 2 * neu[-1] - neu[-2], 2 * dir_[-1] - dir_[-2]
    assert ext_d < 1.0 < ext_n  # the two truncations bracket the infinite domain
    # the mean cancels the box truncation to O((b/R)^4): measured 1.4e-5 from the
    # closed form; each alone carries the O((b/R)^2) box error (+5.4e-3, -5.3e-3)
    assert abs(0.5 * (ext_n + ext_d) - 1.0) < 1.5e-3
    assert abs(ext_n - 1.0) < 0.01 and abs(ext_d - 1.0) < 0.01
    dbl = np.array([_added_mass_per_length(_strip_mesh(k, True), ()) for k in (2, 4, 8)]) / ref
    assert np.all(np.diff(dbl) < 0) and np.all(dbl > 1.0)


@pytest.fixture(scope="module")
def finite_band():
    """Added mass of the rigid finite band over strip theory, fluid levels 1 and 2."""
    strip = RHO * np.pi * 0.47**2 / 4 * 2.4
    vals = []
    for lvl in (1, 2):
        mesh = BoxMesh(x_margin=1.0, y_margin=1.0, z_extent=1.0, nx_band=12 * lvl,
                       ny_band=2 * lvl, nx_margin=5 * lvl, ny_margin=6 * lvl, nz=6 * lvl,
                       grading=6.0, slit_x_ends=True, slit_y_edges=False, symmetric_half=True)
        vals.append(_added_mass_per_length(mesh, ("x-", "x+", "y+", "z-", "z+"))
                    * mesh.length / strip)
    return vals


def _default_mu(default):
    mesh, m = default
    x = mesh.string_x[1:-1]
    w = np.sin(np.pi * x / mesh.length)
    h = mesh.length / mesh.n_string_elements
    return [(w @ static_added_mass(m, mesh, RHO, rel) @ w) / (0.017 * h * (w @ w))
            for rel in ((), m.radiating_faces)]


@pytest.mark.slow
def test_added_mass_finite_band_below_strip_theory(finite_band):
    """Rigid band L = 2.4 m x b = 0.47 m (L/b = 5.1) in a 1 m pressure-release box.

    Strip theory rho pi b^2 L / 4 ignores the flow around the ends, so a finite plate
    has less added mass (end relief; the aspect-ratio coefficient is < 1 and -> 1 as
    L/b -> infinity); the Dirichlet box and the conforming FE both underestimate too,
    so the values are rigorous lower bounds and increase under refinement. Observed
    0.755 (level 1) and 0.829 (level 2, 19 k DOFs) of strip theory; with rigid walls
    0.771 / 0.849; a 2 m box at level 3 (62 k DOFs, too slow for the suite) gave 0.851 /
    0.854, still O(h)-converging -- the converged coefficient is about 0.9.
    """
    vals = finite_band
    assert 0.7 < vals[0] < vals[1] < 1.0


def test_default_mesh_added_mass_magnitude(default):
    """Sine mode on the default (paper-size) mesh: mu = m_a/m close to strip theory.

    physics.md §4: strip theory gives mu = 12.2 for m = 17 g/m; the doubled free edges
    widen the slit a little, the coarse mesh and the end relief reduce it. Observed
    mu = 10.87 (rigid walls) and 10.26 (radiating faces as p = 0).
    """
    mu = _default_mu(default)
    assert mu[1] < mu[0] < 12.2  # below strip theory: end relief, the box, the FE energy


@pytest.mark.regression
def test_regression_pin_added_mass_values(finite_band, default):
    """Regression pins: added masses this code computed, with no independent reference.

    A failure means the computation changed (mesh, assembly, solver), not that it is
    wrong: the verification is the bounds above and the strip-theory convergence.
    """
    np.testing.assert_allclose(finite_band, [0.7554777103, 0.8291353450], rtol=1e-9)
    np.testing.assert_allclose(_default_mu(default), [10.868889131, 10.258687084], rtol=1e-9)
