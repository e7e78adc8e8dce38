r"""The air of the band in air: its parameters and, per geometry, its FE model.

One fluid geometry (band, box, mesh level, sound speed, radiating faces) has one mesh and
one set of acoustic matrices (:mod:`contband.systems.fluid.acoustic`), cached and shared
by every :class:`~contband.systems.fluid.band.BandInAir` on it (parameter sweeps reuse
them), and so are what is computed from them once: the symmetry classes of the pressure
field (the band loads only the class odd in :math:`z` and even in :math:`y`), the fluid
modes :math:`H\phi = \theta L\phi` and the incompressible added mass. The reduced bases
of the condensation, which grow as they are used, are shared within one run only
(:mod:`contband._core.scope`). Also the sizes of a geometry counted without building it (for
the memory estimates).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core import scope, threads
from contband._core.symmetric import start_vector
from contband.systems._base import Parameter
from contband.systems.fluid.acoustic import assemble, parity_basis, static_added_mass
from contband.systems.fluid.mesh import BoxMesh
from contband.systems.fluid.reduced import CondensationBasis

#: ``radiation`` choices and the outer faces they name.
RADIATION = {"none": (), "z": ("z-", "z+"), "x": ("x-", "x+"), "y": ("y-", "y+"),
             "xz": ("x-", "x+", "z-", "z+"), "all": ("x-", "x+", "y-", "y+", "z-", "z+")}

FLUID_PARAMETERS = (
    Parameter("air_density", 1.2, "kg/m^3", "air density rho_f (assumed; not in [KL09])",
              lower=0.0),
    Parameter("sound_speed", 343.0, "m/s", "speed of sound c_f (assumed)", lower=0.0,
              open_lower=True),
    Parameter("formulation", "decomposed", doc="fluid formulation", kind="choice",
              choices=("full", "decomposed", "modal")),
    Parameter("radiation", "none", doc="outer faces with the radiation condition",
              kind="choice", choices=tuple(RADIATION)),
    Parameter("x_margin", 0.5, "m", "air beyond each support", lower=0.0),
    Parameter("y_margin", 0.5, "m", "air beyond each edge", lower=0.0, open_lower=True),
    Parameter("z_extent", 1.0, "m", "air above and below the band", lower=0.0,
              open_lower=True),
    Parameter("mesh_level", 1, "-",
              "fluid mesh refinement (0: coarse test mesh; l >= 1: l times the density of "
              "the fluid_mesh family's level 1)", lower=0, upper=6, kind="int"),
    Parameter("fluid_mesh", "graded",
              doc="mesh family for mesh_level >= 1: graded (8 elements across the band, "
                  "finest at its edges, margins graded 50:1; F(V = 0) within 1 % of the "
                  "converged value at level 1, 3856 DOFs) or paper (one element across the "
                  "band, margins 3:1, 2872 DOFs like [KL09]'s 2860; +4 % on F(V = 0))",
              kind="choice", choices=("graded", "paper")),
    Parameter("grading", 0.0, "-",
              "ratio of outer to inner element size in the margins (0: the family's own, "
              "50 graded, 3 paper and level 0)", lower=0.0),
    Parameter("half_model", "no", doc="mesh only y >= 0 (exact by symmetry)", kind="choice",
              choices=("no", "yes")),
    Parameter("slit_edges", "doubled",
              doc="band edge nodes: doubled (carry the pressure jump, [KL09] Fig. 1) or "
                  "single (exact slit geometry, the jump vanishes at the edges)",
              kind="choice", choices=("doubled", "single")),
    Parameter("n_modes", 0, "-", "fluid modes of the modal formulation (0 = all; at most "
              "the mesh's fluid DOFs - 1; modal only)", lower=0, upper=10_000_000, kind="int"),
    Parameter("modal_damping", "full", doc="projected radiation damping (modal with "
              "radiation only)", kind="choice", choices=("full", "diagonal")),
    Parameter("static_correction", "yes", doc="residual flexibility of truncated modes (modal "
              "with n_modes >= 1 only)", kind="choice", choices=("yes", "no")),
    Parameter("fluid_solver", "reduced",
              doc="decomposed condensation: reduced (certified reduced basis, residual "
                  "<= 1e-8) or direct (one sparse LU per harmonic and frequency); "
                  "decomposed only",
              kind="choice", choices=("reduced", "direct")),
)


#: Where the fluid parameters without effect elsewhere act: ``(name, applies, where)``,
#: ``applies(p)`` true when ``name`` enters the model of the parameters ``p`` and
#: ``where`` saying so for the message. :func:`inapplicable` refuses a value other than
#: the default where ``applies`` is false (a default never: it is what the model does
#: anyway, and copies, pickles and archives carry every value).
APPLICABILITY = (
    ("n_modes", lambda p: p["formulation"] == "modal", ("formulation = modal", "formulation")),
    ("modal_damping", lambda p: p["formulation"] == "modal",
     ("formulation = modal", "formulation")),
    # the projected damping is the radiation condition's; with none it is zero
    ("modal_damping", lambda p: p["radiation"] != "none",
     ("radiation other than none (the damping it approximates is the radiation "
      "condition's)", "radiation")),
    ("static_correction", lambda p: p["formulation"] == "modal",
     ("formulation = modal", "formulation")),
    ("static_correction", lambda p: p["n_modes"] >= 1,
     ("a truncated mode set (n_modes >= 1; 0 = all modes)", "n_modes")),
    ("fluid_solver", lambda p: p["formulation"] == "decomposed",
     ("formulation = decomposed", "formulation")),
)
# Not listed, because they act everywhere: grading (the margins of both families and of
# level 0), slit_edges, half_model, radiation (every formulation's D; a half model drops
# only the y- face, its symmetry plane), sound_speed. fluid_mesh = paper at mesh_level 0
# is what is built (level 0 is one coarse mesh of the paper's layout: one element across
# the band, grading 3); the default graded is the one without effect there.
# air_density = 0 leaves every fluid parameter without effect, and is accepted: it is
# continued from 0 (vacuum to air).


def inapplicable(p, n_fluid: int | None = None) -> str | None:
    """The one-line refusal of a fluid parameter set where it has no effect, or ``None``.

    ``p`` holds every parameter (validated). Only a value other than the parameter's
    default is refused (:data:`APPLICABILITY`); the first such parameter is named. With
    the mesh's pressure DOFs ``n_fluid`` (known once it is built), also a mode count the
    mesh does not have and ``static_correction`` on all of its modes.
    """
    defaults = {par.name: par.default for par in FLUID_PARAMETERS}
    for name, applies, (where, given) in APPLICABILITY:
        if p[name] != defaults[name] and not applies(p):
            return f"{name} = {p[name]} applies only with {where}; got {given} = {p[given]}"
    if n_fluid is None or p["formulation"] != "modal":
        return None
    if p["n_modes"] > n_fluid - 1:  # n_fluid - 1 modes are all of them
        return (f"n_modes must be 0 (all) or an integer >= 1 and <= {n_fluid - 1} (the fluid "
                f"DOFs of mesh_level = {p['mesh_level']} minus one), got {p['n_modes']}")
    if p["static_correction"] != "yes" and p["n_modes"] == n_fluid - 1:
        return (f"static_correction = {p['static_correction']} applies only with a truncated "
                f"mode set (1 <= n_modes < {n_fluid - 1}, the fluid DOFs minus one); got "
                f"n_modes = {p['n_modes']}")
    return None

#: Graded family (``fluid_mesh="graded"``) at level 1: margin elements along x, elements
#: across the full band width, across one y margin, above/below the band; edge grading of
#: the band (centre/edge element width) and the margin grading.
GRADED = dict(nx_margin=2, ny_band=8, ny_margin=4, nz=6, band_grading=10.0, grading=50.0)


@lru_cache(maxsize=8)
def fluid_domain(length, width, n_elements, x_margin, y_margin, z_extent, level, grading, half,
           sound_speed, radiation, slit_edges="doubled", layout="paper"):
    """Mesh and matrices for one fluid geometry (cached: parameter sweeps reuse them).

    ``layout="paper"`` (and every level 0): one element across the band per level, margins
    3 / 4 / 7 elements per level, grading 3 (level 1: 2872 DOFs). ``layout="graded"``:
    :data:`GRADED` times the level. Why the graded family is the default: the pressure
    jump has a square-root singularity at the free edges; with doubled edge nodes the
    discrete jump decays over the first margin element (the slit is effectively wider by
    about half of it), with single ones over the last band element (narrower). The paper
    layout's level 1 lands 4 % above the converged F(V = 0); grading the band and margins
    towards the edges makes both errors small (docs/fluid.md, studies/linear_band_mesh).
    """
    single = slit_edges == "single"
    if level == 0 or layout == "paper":
        ex, ey, ez, band = (1, 2, 3, 1) if level == 0 else (3 * level, 4 * level, 7 * level,
                                                             level)
        ny = 2 * band if single else band  # elements across the full width
        nxb, bgrad, g = n_elements * band, 1.0, (grading or 3.0)
    else:
        ex, ey, ez = (GRADED[k] * level for k in ("nx_margin", "ny_margin", "nz"))
        ny, nxb = GRADED["ny_band"] * level, n_elements * level
        bgrad, g = GRADED["band_grading"], (grading or GRADED["grading"])
    if half:  # elements across the half width (the same mesh when ny is even)
        ny = ny // 2 if ny % 2 == 0 else ny
    mesh = BoxMesh(length=length, width=width, x_margin=x_margin, y_margin=y_margin,
                   z_extent=z_extent, nx_band=nxb, ny_band=ny,
                   nx_margin=ex if x_margin > 0 else 0, ny_margin=ey, nz=ez, grading=g,
                   band_grading=bgrad, n_string_elements=n_elements, symmetric_half=half,
                   slit_y_edges=not single)
    faces = tuple(f for f in RADIATION[radiation] if not (half and f == "y-"))
    return mesh, assemble(mesh, sound_speed, faces)


def fluid_size(p) -> int:
    """Fluid DOFs of the mesh of the parameters ``p``, counted without building it.

    Grid nodes of the box plus the upper copies of the slit nodes (as in
    :class:`~contband.systems.fluid.mesh.BoxMesh`; exact for the default full-width mesh,
    within a few per cent otherwise).
    """
    level = p["mesh_level"]
    single = p["slit_edges"] == "single"
    half = p["half_model"] == "yes"
    if level == 0 or p.get("fluid_mesh", "paper") == "paper":  # as _fluid builds them
        ex, ey, ez, band = (1, 2, 3, 1) if level == 0 else (3 * level, 4 * level,
                                                             7 * level, level)
        ny, nx_band = (2 * band if single else band), p["n_elements"] * band
    else:
        ex, ey, ez = (GRADED[k] * level for k in ("nx_margin", "ny_margin", "nz"))
        ny, nx_band = GRADED["ny_band"] * level, p["n_elements"] * level
    if half:
        ny = ny // 2 if ny % 2 == 0 else ny
    nx = nx_band + 2 * (ex if p["x_margin"] > 0 else 0)
    ny_tot = ny + (1 if half else 2) * ey
    grid = (nx + 1) * (ny_tot + 1) * (2 * ez + 1)
    doubled = (nx_band - 1) * (ny + (0 if half else 1) - (2 if single else 0))
    return int(grid + max(doubled, 0))


def lu_nonzeros(n_fluid: float) -> float:
    r"""Nonzeros of the sparse LU factors of the fluid matrix :math:`\hat Z` (model).

    Measured with SuperLU: 0.85 M at 2 872 DOFs (level 1), 31.3 M at 20 456 (level 2),
    202.8 M at 66 360 (level 3). The model :math:`2.03\cdot10^8\,(n/66360)^{5/3}` (the
    growth of 3-D fill) gives 1.08 M, 28.6 M and 202.8 M there.
    """
    return 202.8e6 * (float(n_fluid) / 66360.0) ** (5.0 / 3.0)


def coupling_class_basis(mesh: BoxMesh, fluid, parity_z: float = -1.0,
                         parity_y: float = 1.0) -> sp.csr_matrix | None:
    """Orthonormal basis of the pressure fields odd in ``z`` and even in ``y``.

    (Other ``parity_z``, ``parity_y`` = +-1 give the other symmetry classes.)

    The band's load :math:`S` has this symmetry (opposite normals on the two faces,
    uniform deflection across the width), and :math:`H, L, D` commute with both
    reflections, so fluid modes of the other symmetry classes have
    :math:`\\Sigma = \\Phi^TS = 0` and no damping coupling to this class: they never
    respond. Returns ``T`` (one column per node orbit, at most 4 entries) or None when
    the mesh or the matrices lack the symmetry (checked).
    """
    n = fluid.n_fluid
    mirrors = []
    for axis, parity in (("z", parity_z), ("y", parity_y)):
        perm = mesh.mirror(axis)
        if perm is None:
            continue
        p = sp.csr_matrix((np.ones(n), (np.arange(n), perm)), shape=(n, n))
        for a in (fluid.H, fluid.L, fluid.D):
            if a.nnz and abs(p @ a @ p.T - a).max() > 1e-12 * abs(a).max():
                return None
        mirrors.append((perm, parity))
    if not mirrors:
        return None
    t, _ = parity_basis(mirrors)
    if parity_z == -1.0 and parity_y == 1.0:
        # the reductions rely on the load lying in this class: check it
        s = fluid.S.toarray()
        if np.linalg.norm(s - t @ (t.T @ s)) > 1e-12 * np.linalg.norm(s):
            return None
    return t


@lru_cache(maxsize=8)
def class_coordinates(key):
    """Symmetry-class coordinates of the pressures: ``(T, sizes)`` or None.

    ``T`` is orthogonal, its columns the bases of the classes (odd, even), (odd, odd),
    (even, even), (even, odd) in (z, y), the coupling class first; without a ``y``
    mirror (half model) only the two z-classes. In these coordinates H, L, D are block
    diagonal by class and only the first block is loaded by the band.
    """
    mesh, fl = fluid_domain(*key)
    parities = ((-1.0, 1.0), (-1.0, -1.0), (1.0, 1.0), (1.0, -1.0))
    if mesh.mirror("y") is None:
        parities = ((-1.0, 1.0), (1.0, 1.0))
    blocks = [coupling_class_basis(mesh, fl, pz, py) for pz, py in parities]
    if any(b is None for b in blocks):
        return None
    t = sp.hstack(blocks).tocsr()
    if t.shape[1] != fl.n_fluid:
        return None
    return t, tuple(b.shape[1] for b in blocks)


@lru_cache(maxsize=8)
@threads.managed
def fluid_modes(key, n_modes: int):
    """L-orthonormal fluid modes that the band can excite: ``theta, Phi``.

    All modes (``n_modes = 0``): those of the symmetry class of :math:`S`
    (:func:`coupling_class_basis`), a quarter of the DOFs, which is exact; the others
    never respond. A truncated set: the lowest ``n_modes`` of the whole fluid
    (the paper's count), without the constant mode.
    """
    mesh, fl = fluid_domain(*key)
    n = fl.n_fluid
    if n_modes == 0 or n_modes >= n - 1:
        t = coupling_class_basis(mesh, fl)
        if t is not None:
            theta, psi = sla.eigh((t.T @ fl.H @ t).toarray(), (t.T @ fl.L @ t).toarray(),
                                  driver="gvd")
            return theta, np.asarray(t @ psi)
        theta, phi = sla.eigh(fl.H.toarray(), fl.L.toarray(), driver="gvd")
    else:
        # shift-invert about a small negative shift (H is singular)
        shift = -1e-3 * abs(fl.H.diagonal().mean() / fl.L.diagonal().mean())
        # a fixed start vector: ARPACK's default is random, drawn from a generator that
        # lives in the process, so the modes (and their signs) changed from call to call
        theta, phi = spla.eigsh(fl.H.tocsc(), k=n_modes + 1, M=fl.L.tocsc(), sigma=shift,
                                which="LM", v0=start_vector(n))
        order = np.argsort(theta)
        theta, phi = theta[order], phi[:, order]
    # drop the constant-pressure mode (theta = 0); it does not couple: S^T 1 = 0
    return theta[1:], phi[:, 1:]


def condensation_basis(key) -> CondensationBasis:
    r"""The reduced basis of one fluid geometry, shared by the systems on it within a run.

    It grows with the frequencies asked for, and what it returns depends on its content
    at the level of rounding, so it lives for one run (:mod:`contband._core.scope`: one
    analysis or task), not for the process: a branch's bits do not depend on what ran
    before it. It works on the loaded symmetry class (:func:`coupling_class_basis`, a
    quarter of the fluid), which is exact: :math:`S^T\hat Z^{-1}S = S_c^T\hat Z_c^{-1}S_c`
    with :math:`S_c = T^TS`, :math:`\hat Z_c = T^T\hat ZT`, since :math:`S` lies in that
    class and :math:`\hat Z` keeps it.
    """
    return scope.cached(("condensation_basis", key), lambda: _condensation_basis(key))


@threads.managed
def _condensation_basis(key) -> CondensationBasis:
    mesh, fl = fluid_domain(*key)
    t = coupling_class_basis(mesh, fl)
    if t is None:
        return CondensationBasis(fl.H, fl.L, fl.D, fl.S.toarray())
    tt = t.T.tocsr()
    return CondensationBasis(tt @ fl.H @ t, tt @ fl.L @ t, tt @ fl.D @ t,
                             np.asarray(tt @ fl.S.toarray()))


def modal_basis(key, n_modes: int) -> CondensationBasis:
    r"""Reduced basis of the modal system :math:`\Theta - s^2I + is\Delta` (full damping).

    Per run, like :func:`condensation_basis`.
    """
    return scope.cached(("modal_basis", key, n_modes), lambda: _modal_basis(key, n_modes))


@threads.managed
def _modal_basis(key, n_modes: int) -> CondensationBasis:
    mesh, fl = fluid_domain(*key)
    theta, phi = fluid_modes(key, n_modes)
    band_w = np.asarray(phi.T @ fl.S)  # Sigma on the transverse DOFs
    return CondensationBasis(np.diag(theta), np.eye(theta.size), phi.T @ (fl.D @ phi), band_w)


@lru_cache(maxsize=8)
@threads.managed
def unit_added_mass(key) -> np.ndarray:
    """Incompressible added mass :math:`S^TH^+S` per unit density (fluid string nodes)."""
    mesh, fl = fluid_domain(*key)
    return static_added_mass(fl, mesh, 1.0) * mesh.symmetry_factor

