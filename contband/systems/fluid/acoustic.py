r"""Vectorised assembly of the acoustic FE matrices of [KL09] Eqs. (3)-(5), (8).

All element integrals are evaluated for all elements at once: the Jacobian of every
element at every Gauss point comes from one ``einsum``, element matrices from batched
matrix products, and the global matrices from a single COO -> CSR conversion (which
sums the duplicate entries). Trilinear hexahedra use 2x2x2 Gauss points, bilinear
boundary quads 2x2 -- exact for the (affine, axis-aligned) elements of
:class:`~contband.systems.fluid.mesh.BoxMesh` and for the string coupling.

Matrices ([KL09] §2)
--------------------
.. math::

    L = \frac{1}{c^2}\int_V N^{pT} N^p\,dV, \quad
    H = \int_V \nabla N^{pT} \nabla N^p\,dV, \quad
    D = \frac{1}{c}\int_{A_t} N^{pT} N^p\,dA, \quad
    S = \int_{A_u} N^{pT}\, n\, N\,dA .

``n`` is the outward normal of the fluid on the band (``-e_z`` above, ``+e_z`` below,
see :mod:`~contband.systems.fluid.mesh`), ``N`` the transverse string shape functions
(hat functions of linear string elements, uniform across the width, [KL09] §2.2).
With the fluid equation ``L p'' + D p' + H p = -rho_f S q''`` (Eqs. 2, 9) and the
structural load ``S^T p`` (Eq. 7) the incompressible limit gives the added-mass
matrix ``rho_f S^T H^+ S`` (:func:`static_added_mass`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, final

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.errors import ParameterError
from contband.systems.fluid.mesh import FACE_NAMES, BoxMesh
from contband.systems.fluid.ordering import nested_dissection

_G = 1.0 / np.sqrt(3.0)
#: Local coordinates of the 8 hexahedron nodes in the standard trilinear order.
_HEX_XI = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
     [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float
)
_QUAD_XI = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)


def _hex_rule() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2x2x2 Gauss rule: shape values ``(8g, 8a)``, gradients ``(8g, 8a, 3)``, weights."""
    gp = _G * _HEX_XI  # the Gauss points have the same sign pattern as the nodes
    f = 1.0 + gp[:, None, :] * _HEX_XI[None, :, :]  # (g, a, 3): 1 + xi_g * xi_a
    n = 0.125 * f.prod(axis=2)
    dn = np.empty((8, 8, 3))
    for d in range(3):  # d/dxi_d of prod_e (1 + xi_e xi_a,e) / 8; loop over 3 axes only
        others = [e for e in range(3) if e != d]
        dn[:, :, d] = 0.125 * _HEX_XI[None, :, d] * f[:, :, others[0]] * f[:, :, others[1]]
    return n, dn, np.ones(8)


def _quad_rule() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2x2 Gauss rule: shape values ``(4g, 4a)``, gradients ``(4g, 4a, 2)``, weights."""
    gp = _G * _QUAD_XI
    f = 1.0 + gp[:, None, :] * _QUAD_XI[None, :, :]
    n = 0.25 * f.prod(axis=2)
    dn = np.stack((0.25 * _QUAD_XI[None, :, 0] * f[:, :, 1],
                   0.25 * _QUAD_XI[None, :, 1] * f[:, :, 0]), axis=2)
    return n, dn, np.ones(4)


def _scatter(conn: np.ndarray, kes: Sequence[np.ndarray], n: int) -> list[sp.csr_matrix]:
    """Sum element matrices ``ke`` (n_el, m, m) with connectivity ``conn`` into CSR.

    The index arrays are built once and shared by all matrices in ``kes``.
    """
    n_el, m = conn.shape
    idx = conn.astype(np.int32 if n < 2**31 else np.int64)
    rows = np.broadcast_to(idx[:, :, None], (n_el, m, m)).ravel()
    cols = np.broadcast_to(idx[:, None, :], (n_el, m, m)).ravel()
    out = []
    for ke in kes:
        a = sp.coo_matrix((ke.ravel(), (rows, cols)), shape=(n, n)).tocsr()
        a.sum_duplicates()
        out.append(a)
    return out


def _hex_metric_tensors() -> tuple[np.ndarray, np.ndarray]:
    """Reference-element tensors for the single-GEMM assembly.

    Returns ``TN[g, ab] = N_a N_b`` (shape ``(8, 64)``) and
    ``TG[g k l, ab] = dN_a/dxi_k dN_b/dxi_l`` (shape ``(72, 64)``) at the Gauss points.
    """
    n, dn, _ = _hex_rule()
    tn = np.einsum("ga,gb->gab", n, n).reshape(8, 64)
    tg = np.einsum("gak,gbl->gklab", dn, dn).reshape(72, 64)
    return tn, tg


_TN, _TG = _hex_metric_tensors()
_N_HEX, _DN_HEX, _W_HEX = _hex_rule()


def hexahedron_matrices(nodes: np.ndarray, hexes: np.ndarray) -> tuple[sp.csr_matrix,
                                                                       sp.csr_matrix]:
    r"""Volume mass ``int N^T N dV`` and stiffness ``int grad N^T grad N dV``.

    With ``J[i, j] = dx_j/dxi_i`` at every element and Gauss point (one ``einsum``),
    the gradients are ``grad_x N = J^{-1} grad_xi N``, so

    .. math::

        H_e = \sum_g w_g \det J_g\, \nabla_\xi N^T (J_g^{-T} J_g^{-1}) \nabla_\xi N .

    The metric ``w det J J^{-T} J^{-1} = w C C^T / det J`` is formed from the cofactor
    rows ``C`` (cross products of the rows of ``J``), and all element matrices follow
    from one matrix product ``(n_el, 72) @ (72, 64)`` with a reference tensor.

    Parameters
    ----------
    nodes
        Node coordinates, shape ``(n_nodes, 3)``.
    hexes
        Trilinear hexahedra, shape ``(n_el, 8)``, standard node order.

    Returns
    -------
    mass, stiffness
        Symmetric CSR matrices, shape ``(n_nodes, n_nodes)``.

    Raises
    ------
    ParameterError
        If an element is inverted or degenerate (``det J <= 0`` at a Gauss point).
    """
    xe = nodes[hexes]  # (e, a, 3)
    jac = np.einsum("gai,eaj->egij", _DN_HEX, xe, optimize=True)  # (e, g, 3, 3)
    r0, r1, r2 = jac[:, :, 0, :], jac[:, :, 1, :], jac[:, :, 2, :]
    # Columns of J^{-1} are the cofactor vectors / det:  J^{-1}[:, k] = c_k / det.
    cof = np.stack((np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)), axis=2)
    det = np.einsum("egj,egj->eg", r0, cof[:, :, 0, :])
    if np.any(det <= 0.0):
        raise ParameterError("mesh has inverted or degenerate hexahedra (det J <= 0)")
    # metric[e, g, k, l] = w det (J^{-T} J^{-1})_{kl} = w (c_k . c_l) / det
    metric = np.einsum("egkj,eglj->egkl", cof, cof, optimize=True)
    metric *= (_W_HEX[None, :] / det)[:, :, None, None]
    n_el = hexes.shape[0]
    he = (metric.reshape(n_el, 72) @ _TG).reshape(n_el, 8, 8)
    le = ((det * _W_HEX[None, :]) @ _TN).reshape(n_el, 8, 8)
    mass, stiff = _scatter(hexes, (le, he), nodes.shape[0])
    return mass, stiff


def quad_mass(nodes: np.ndarray, quads: np.ndarray) -> sp.csr_matrix:
    """Surface mass ``int N^T N dA`` of bilinear quads in 3-D (2x2 Gauss).

    Parameters
    ----------
    nodes
        Node coordinates, shape ``(n_nodes, 3)``.
    quads
        Quad connectivity, shape ``(n_quads, 4)``.

    Returns
    -------
    scipy.sparse.csr_matrix
        Shape ``(n_nodes, n_nodes)``.
    """
    n, dn, w = _quad_rule()
    if quads.shape[0] == 0:
        return sp.csr_matrix((nodes.shape[0], nodes.shape[0]))
    xe = nodes[quads]  # (q, a, 3)
    t = np.einsum("gai,eaj->egij", dn, xe, optimize=True)  # tangents (q, g, 2, 3)
    da = np.linalg.norm(np.cross(t[:, :, 0, :], t[:, :, 1, :]), axis=-1) * w[None, :]
    nn = np.einsum("ga,gb->gab", n, n).reshape(4, 16)
    me = (da @ nn).reshape(-1, 4, 4)
    return _scatter(quads, (me,), nodes.shape[0])[0]


def string_interpolation(mesh: BoxMesh, include_supports: bool = False) -> sp.csr_matrix:
    """Interpolation ``P`` from string nodal values ``w`` to fluid nodes on the band.

    ``(P w)_i`` is the transverse displacement, piecewise linear along ``x`` between the
    string nodes and uniform across the width ([KL09] §2.2), at fluid node ``i`` if
    that node lies on the band rectangle (either copy), else 0.

    Parameters
    ----------
    mesh
        The fluid mesh.
    include_supports
        If ``False`` (default) the columns are the ``n_string_elements - 1`` interior
        string nodes (``w = 0`` at the supports); if ``True`` all string nodes.

    Returns
    -------
    scipy.sparse.csr_matrix
        Shape ``(n_fluid, n_columns)``.
    """
    on_band = np.flatnonzero(mesh.band_node_mask())
    ib = mesh.node_ijk[on_band, 0] - mesh.nx_margin  # 0 .. nx_band
    r = mesh.refinement
    s0 = np.minimum(ib // r, mesh.n_string_elements - 1)
    frac = (ib - s0 * r) / r
    rows = np.concatenate((on_band, on_band))
    cols = np.concatenate((s0, s0 + 1))
    vals = np.concatenate((1.0 - frac, frac))
    p = sp.coo_matrix((vals, (rows, cols)),
                      shape=(mesh.n_nodes, mesh.n_string_elements + 1)).tocsr()
    p.eliminate_zeros()
    return p if include_supports else p[:, 1:-1]


@final
@dataclass(frozen=True)
class AcousticMatrices:
    """Fluid matrices of [KL09] Eqs. (3)-(5), (8) on a :class:`BoxMesh`.

    Attributes
    ----------
    L
        Fluid "mass" ``c^-2 int N^T N dV``, CSR ``(n_fluid, n_fluid)``.
    H
        Fluid "stiffness" ``int grad N^T grad N dV``, CSR ``(n_fluid, n_fluid)``.
    D
        Radiation "damping" ``c^-1 int_{A_t} N^T N dA``, CSR ``(n_fluid, n_fluid)``.
    S
        Coupling ``int_{A_u} N^{pT} n N dA`` for the transverse string DOFs,
        CSR ``(n_fluid, n_string_columns)``; column ``m`` belongs to string node
        ``string_nodes[m]``.
    string_nodes
        String node numbers (``0 .. n_string_elements``) of the columns of ``S``.
    sound_speed
        ``c`` [m/s].
    radiating_faces
        Outer faces carrying the radiation condition (``A_t``).
    metadata
        Mesh summary and sizes, for archives.
    """

    L: sp.csr_matrix
    H: sp.csr_matrix
    D: sp.csr_matrix
    S: sp.csr_matrix
    string_nodes: np.ndarray
    sound_speed: float
    radiating_faces: tuple[str, ...]
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_fluid(self) -> int:
        """Number of fluid pressure DOFs."""
        return int(self.H.shape[0])

    def coupling(self, w_dofs: Sequence[int] | np.ndarray, n_dofs: int) -> sp.csr_matrix:
        """Scatter ``S`` into a structural DOF layout.

        Parameters
        ----------
        w_dofs
            Structural DOF index of the transverse displacement of each column of ``S``
            (i.e. of string node ``string_nodes[m]``).
        n_dofs
            Total number of structural DOFs (e.g. 22 for ``(u, w)`` at 11 nodes).

        Returns
        -------
        scipy.sparse.csr_matrix
            Shape ``(n_fluid, n_dofs)``, zero in the non-transverse columns.
        """
        w_dofs = np.asarray(w_dofs, dtype=np.int64)
        if w_dofs.shape != (self.S.shape[1],):
            raise ParameterError(
                f"w_dofs must have {self.S.shape[1]} entries (one per column of S), "
                f"got shape {w_dofs.shape}"
            )
        if np.any((w_dofs < 0) | (w_dofs >= n_dofs)) or np.unique(w_dofs).size != w_dofs.size:
            raise ParameterError(f"w_dofs must be distinct indices in [0, {n_dofs})")
        scatter = sp.csr_matrix(
            (np.ones(w_dofs.size), (np.arange(w_dofs.size), w_dofs)),
            shape=(w_dofs.size, n_dofs),
        )
        return (self.S @ scatter).tocsr()


def assemble(
    mesh: BoxMesh,
    sound_speed: float,
    radiating_faces: Sequence[str] = (),
    include_supports: bool = False,
) -> AcousticMatrices:
    """Assemble ``L, H, D, S`` of [KL09] Eqs. (3)-(5), (8) on ``mesh``.

    Parameters
    ----------
    mesh
        The fluid mesh (its ``n_string_elements`` defines the string shape functions).
    sound_speed
        Speed of sound ``c`` [m/s] (``> 0``).
    radiating_faces
        Outer faces forming the truncation boundary ``A_t`` with the plane-wave
        radiation condition ``dp/dn = -p'/c``; the other outer faces are rigid walls
        (natural condition). ``"all"`` means all six faces (all but ``"y-"`` for a half
        model, whose ``"y-"`` face is the symmetry plane).
    include_supports
        Give ``S`` one column per string node including the supports (default: interior
        nodes only, ``w = 0`` at the supports).

    Returns
    -------
    AcousticMatrices
        The matrices and metadata.

    Raises
    ------
    ParameterError
        For a non-positive sound speed, an unknown face, or the symmetry plane listed as
        radiating.
    """
    if not (np.isfinite(sound_speed) and sound_speed > 0):
        raise ParameterError(f"sound_speed must be finite and > 0, got {sound_speed!r}")
    if isinstance(radiating_faces, str):
        if radiating_faces != "all":
            radiating_faces = (radiating_faces,)
        else:
            radiating_faces = tuple(f for f in FACE_NAMES
                                    if not (mesh.symmetric_half and f == "y-"))
    faces = tuple(dict.fromkeys(radiating_faces))
    for f in faces:
        if f not in FACE_NAMES:
            raise ParameterError(f"radiating face must be one of {FACE_NAMES}, got {f!r}")
        if mesh.symmetric_half and f == "y-":
            raise ParameterError("face 'y-' is the symmetry plane of the half model; "
                                 "it cannot carry the radiation condition")
    c = float(sound_speed)
    mass, stiff = hexahedron_matrices(mesh.nodes, mesh.hexes)
    if faces:
        quads = np.concatenate([mesh.boundary_faces(f) for f in faces], axis=0)
        d = quad_mass(mesh.nodes, quads) / c
    else:
        d = sp.csr_matrix((mesh.n_nodes, mesh.n_nodes))

    # S = sum_sides n_z * M_side @ P : the hat functions are linear on every fluid face
    # (string nodes are fluid nodes), so interpolating them is exact.
    p = string_interpolation(mesh, include_supports)
    s = sp.csr_matrix((mesh.n_nodes, p.shape[1]))
    for side in ("upper", "lower"):
        quads, normal = mesh.band_faces(side)
        s = s + normal[2] * (quad_mass(mesh.nodes, quads) @ p)
    s = s.tocsr()
    s.eliminate_zeros()
    string_nodes = np.arange(mesh.n_string_elements + 1)
    if not include_supports:
        string_nodes = string_nodes[1:-1]
    meta: dict[str, Any] = dict(mesh.summary())
    meta.update(
        sound_speed=c,
        radiating_faces=faces,
        radiating_area=float(sum(mesh.face_area(f) for f in faces)),
        symmetry_factor=mesh.symmetry_factor,
        n_fluid=mesh.n_nodes,
    )
    return AcousticMatrices(
        L=(mass / c**2).tocsr(), H=stiff, D=d.tocsr(), S=s, string_nodes=string_nodes,
        sound_speed=c, radiating_faces=faces, metadata=meta,
    )


def static_added_mass(
    matrices: AcousticMatrices,
    mesh: BoxMesh,
    density: float,
    pressure_release_faces: Sequence[str] = (),
) -> np.ndarray:
    """Incompressible added-mass matrix ``rho_f S^T H^+ S`` of the string DOFs.

    In the limit ``c -> inf`` (``L, D -> 0``) the fluid equation ``H p = -rho_f S q''``
    ([KL09] Eqs. 2, 9) makes the fluid load ``S^T p = -M_a q''`` with
    ``M_a = rho_f S^T H^+ S``.

    It is solved in the symmetry class of the load (odd in ``z``, even in ``y``: a
    quarter of the pressures, exact, :func:`_static_system`) by one sparse LU of the SPD
    matrix in nested-dissection order (:mod:`~contband.systems.fluid.ordering`), all
    string DOFs at once: at graded level 3 (half model, 45 745 DOFs) in 1/30 to 1/40 of
    the time of one LU of the whole grounded matrix in SuperLU's default order, the same
    added mass to 5e-13 (2e-12 with 1.65 cm side margins, where the old solve is the less
    accurate one; studies/benchmarks/bench_static_added_mass.py and its README).

    Parameters
    ----------
    matrices
        Output of :func:`assemble` on ``mesh``.
    mesh
        The mesh (for the outer faces and the mirror symmetries).
    density
        Fluid density ``rho_f`` [kg/m^3].
    pressure_release_faces
        Outer faces with ``p = 0`` (Dirichlet). Without any, the remaining faces are
        rigid walls and ``H`` is singular (constant pressure), which is harmless: the
        fields odd in ``z`` have no constant part, and without that mirror one node is
        grounded, exact because every column of ``S`` sums to zero (``S^T 1 = 0``: the
        two faces of the slit carry opposite normals).

    Returns
    -------
    numpy.ndarray
        Dense, symmetric ``(n_cols, n_cols)`` added mass of the half model if
        ``mesh.symmetric_half`` (multiply by ``mesh.symmetry_factor`` for the band).
    """
    if not (np.isfinite(density) and density > 0):
        raise ParameterError(f"density must be finite and > 0, got {density!r}")
    n = matrices.n_fluid
    fixed = np.zeros(n, dtype=bool)
    for f in pressure_release_faces:
        fixed[mesh.boundary_faces(f).ravel()] = True
    h, rhs, ijk = _static_system(mesh, matrices.H, matrices.S, fixed)
    # SPD: no pivoting, the nested-dissection order as it is (SuperLU only post-orders it)
    order = nested_dissection(ijk)
    lu = spla.splu(h[order][:, order].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    rhs = rhs[order]
    ma = density * (rhs.T @ lu.solve(rhs))
    return 0.5 * (ma + ma.T)


def _static_system(mesh: BoxMesh, h: sp.csr_matrix, s: sp.csr_matrix, fixed: np.ndarray):
    r"""``(H_c, S_c, ijk)``: the SPD system of :func:`static_added_mass` and its nodes' indices.

    The load lies in the fields odd in ``z`` and even in ``y`` (opposite normals on the
    two faces, uniform deflection across the width), and ``H`` keeps that class, so
    :math:`S^TH^+S = S_c^TH_c^{-1}S_c` with :math:`H_c = T^THT`, :math:`S_c = T^TS` exactly
    (:func:`parity_basis`; each mirror used only where ``H``, ``S`` and the ``p = 0``
    faces have its symmetry, checked). That is a quarter of the unknowns (half in a half
    model), and an odd field has no constant part: ``H_c`` is regular. Without the ``z``
    mirror and without ``p = 0`` faces one node is grounded, which is exact because
    :math:`S^T1 = 0`. ``ijk``: the grid indices of each unknown's representative node.
    """
    n = h.shape[0]
    mirrors = []
    for axis, parity in (("z", -1.0), ("y", 1.0)):
        perm = mesh.mirror(axis)
        if perm is None or np.any(fixed[perm] != fixed):
            continue
        if abs(h[perm][:, perm] - h).max() > 1e-12 * abs(h).max():
            continue
        if s.nnz and abs(s[perm] - parity * s).max() > 1e-12 * abs(s).max():
            continue
        mirrors.append((perm, parity))
    if mirrors:
        t, reps = parity_basis(mirrors)
    else:
        t, reps = None, np.arange(n)
    free = ~fixed[reps]
    if not fixed.any() and not any(parity < 0 for _, parity in mirrors):
        free[0] = False  # the field class holds the constant: ground its first unknown
    reps = reps[free]
    if t is None:
        return h[reps][:, reps], s[reps].toarray(), mesh.node_ijk[reps]
    t = t[:, free]
    tt = t.T.tocsr()
    return tt @ h @ t, (tt @ s).toarray(), mesh.node_ijk[reps]


def parity_basis(mirrors: Sequence[tuple[np.ndarray, float]]) -> tuple[sp.csr_matrix,
                                                                       np.ndarray]:
    """Orthonormal basis of the nodal fields with given parities under commuting mirrors.

    Parameters
    ----------
    mirrors
        ``(perm, parity)`` pairs: ``perm`` the node permutation of a reflection
        (:meth:`~contband.systems.fluid.mesh.BoxMesh.mirror`), ``parity`` ``+1`` (even
        fields, ``p[perm] = p``) or ``-1`` (odd); at least one.

    Returns
    -------
    T, reps
        ``T`` (CSR, ``n`` rows): one column per node orbit that carries such a field (at
        most 4 nonzeros; nodes fixed by an odd reflection carry none); ``reps[m]``: the
        smallest node number of the orbit of column ``m`` (increasing).
    """
    n = mirrors[0][0].size
    eye = sp.identity(n, format="csr")
    proj, reps = eye, np.arange(n)
    for perm, parity in mirrors:
        p = sp.csr_matrix((np.ones(n), (np.arange(n), perm)), shape=(n, n))
        proj = proj @ (0.5 * (eye + parity * p))
        reps = np.minimum(reps, reps[perm])  # smallest node index of each orbit
    reps = np.unique(reps)
    t = proj[:, reps].tocsc()
    norms = np.sqrt(np.asarray(t.multiply(t).sum(axis=0))).ravel()
    keep = norms > 1e-12  # nodes fixed by the odd reflection carry no odd field
    return (t[:, keep] @ sp.diags(1.0 / norms[keep])).tocsr(), reps[keep]
