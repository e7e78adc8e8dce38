r"""Structured hexahedral mesh of the air box around the band, with a zero-thickness slit.

Geometry and coordinates ([KL09] Fig. 1)
----------------------------------------
* ``x`` along the span: the band runs from the support at ``x = 0`` to the support at
  ``x = L`` (``length``);
* ``y`` across the width: the band covers ``-b/2 <= y <= b/2`` (``width``);
* ``z`` normal to the band: the band lies in the plane ``z = 0``.

The box is ``[-x_margin, L + x_margin] x [-b/2 - y_margin, b/2 + y_margin] x
[-z_extent, z_extent]`` (with ``symmetric_half`` only ``y >= 0`` is meshed). Along
``x`` the band is divided into ``nx_band`` equal elements, which must be an integer
multiple of the string's ``n_string_elements`` so that every string node is a fluid
node; across the width ``ny_band`` equal elements (default 1: "two fluid nodes in the
width of the band", [KL09] §2.2); every margin has ``nx_margin`` / ``ny_margin`` /
``nz`` elements growing geometrically away from the band, the ratio of the last to the
first element being ``grading``.

Slit and double nodes ([KL09] §2.2, physics.md §4/§6)
-----------------------------------------------------
The band is a zero-thickness slit so that the pressure may jump across it. The mesh
nodes of the plane ``z = 0`` that lie on the slit are **doubled**: the original node
(the *lower copy*) belongs to the elements below the band (``z < 0``), a new node
(the *upper copy*, numbered after all grid nodes) to the elements above. Which
nodes of the band rectangle are doubled:

* nodes strictly inside the band (``0 < x < L``, ``|y| < b/2``): always doubled;
* free edges ``y = +-b/2`` (``slit_y_edges``, default ``True``): doubled. The exact
  pressure jump of a thin plate vanishes at a free edge like a square root, so a
  *single* node there would also be defensible, but with the default ``ny_band = 1``
  there are no nodes strictly inside the width and single edge nodes would close the
  slit completely (no load on the band). With doubled edges the discrete jump decays
  linearly to zero over the first margin element (the z = 0 faces of that element row
  are half split: the effective slit is wider and the added mass overestimated, +7 %
  at the finest level of the strip test in ``tests/test_acoustic.py``); with single
  edges it decays over the last band element (underestimate). Both converge to the
  continuum slit as the mesh is refined; the doubled variant is what [KL09] Fig. 1
  implies.
* support lines ``x = 0`` and ``x = L`` (``slit_x_ends``, default ``False``): single.
  The band ends at the supports (line supports, no wall: the air flows around them),
  so the jump vanishes there, and the string has ``w = 0`` at the supports anyway. Set
  ``slit_x_ends=True`` for a plate that is rigid up to its ends (used by the added-mass
  checks with ``x_margin = 0``, where the ``x`` faces act as mirror planes).

Normals
-------
:meth:`BoxMesh.band_faces` returns the interface quads on the upper and lower side of
the slit oriented with the **outward normal of the fluid domain**, the normal of
[KL09] Eqs. (6), (8), (9): ``-e_z`` for the fluid above the band, ``+e_z`` for the fluid
below. With this choice :math:`S^T p` (Eq. 7) is the transverse (``+z``) load
:math:`\int N (p_{below} - p_{above}) dA` on the band.

Default and refined meshes
--------------------------
The defaults (``x_margin = 0.5 m``, ``y_margin = 0.5 m``, ``z_extent = 1 m``, the
[KL09] band ``L = 2.4 m``, ``b = 0.47 m``, 12 x 1 band elements, margins 3 / 4 / 7
elements, grading 3) give 2872 fluid DOFs, close to the 2860 of [KL09] §4.2 (their
box is not given; see physics.md §8.5). :meth:`BoxMesh.refined` halves every element
(20 456 DOFs, 7.1x).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple, final

import numpy as np

from contband._core.errors import ParameterError

#: Outer face names and the local hexahedron face (node positions in the standard
#: trilinear ordering) that lies on it, ordered so that the right-hand normal points
#: out of the element.
FACE_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+")
_LOCAL_FACES = {
    "x-": (0, 4, 7, 3),
    "x+": (1, 2, 6, 5),
    "y-": (0, 1, 5, 4),
    "y+": (3, 7, 6, 2),
    "z-": (0, 3, 2, 1),
    "z+": (4, 5, 6, 7),
}
_FACE_AXIS = {"x-": (0, 0), "x+": (0, 1), "y-": (1, 0), "y+": (1, 1), "z-": (2, 0), "z+": (2, 1)}
_NORMALS = {
    "x-": (-1.0, 0.0, 0.0),
    "x+": (1.0, 0.0, 0.0),
    "y-": (0.0, -1.0, 0.0),
    "y+": (0.0, 1.0, 0.0),
    "z-": (0.0, 0.0, -1.0),
    "z+": (0.0, 0.0, 1.0),
}
#: Local (i, j, k) offsets of the 8 hexahedron nodes: standard trilinear ordering
#: (-,-,-), (+,-,-), (+,+,-), (-,+,-), (-,-,+), (+,-,+), (+,+,+), (-,+,+).
HEX_OFFSETS = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]
)


class InterfaceFaces(NamedTuple):
    """Quads of one side of the band interface.

    Attributes
    ----------
    quads
        Node indices, shape ``(n_quads, 4)``, counter-clockwise about ``normal``.
    normal
        Unit outward normal of the fluid on this side, shape ``(3,)``.
    """

    quads: np.ndarray
    normal: np.ndarray


def graded_coordinates(length: float, n: int, grading: float) -> np.ndarray:
    """Node positions ``0 = s_0 < ... < s_n = length`` with geometric grading.

    Parameters
    ----------
    length
        Total length of the graded segment.
    n
        Number of elements (``0`` returns ``[0.0]``).
    grading
        Ratio of the last to the first element size (``1`` = uniform).

    Returns
    -------
    numpy.ndarray
        ``n + 1`` increasing positions, the first element the smallest.
    """
    if n == 0:
        return np.zeros(1)
    ratio = grading ** (1.0 / (n - 1)) if n > 1 else 1.0
    sizes = ratio ** np.arange(n)
    s = np.concatenate(([0.0], np.cumsum(sizes)))
    return length * s / s[-1]


def _check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    ok = value >= 0 if allow_zero else value > 0
    if not (np.isfinite(value) and ok):
        rel = ">=" if allow_zero else ">"
        raise ParameterError(f"{name} must be finite and {rel} 0, got {value!r}")


def _check_int(name: str, value: int, minimum: int) -> None:
    if not (isinstance(value, (int, np.integer)) and value >= minimum):
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@final
@dataclass(frozen=True)
class BoxMesh:
    """Structured hexahedral air box around a band with a doubled-node slit.

    See the module docstring for the geometry, the slit and the normal conventions.

    Parameters
    ----------
    length
        Band span ``L`` [m] (support to support).
    width
        Band width ``b`` [m].
    x_margin
        Extent of the box beyond each support along ``x`` [m] (``0``: the box ends at
        the supports; then ``nx_margin`` must be 0).
    y_margin
        Extent of the box beyond each free edge along ``y`` [m].
    z_extent
        Extent of the box above and below the band [m].
    nx_band
        Elements along the band span; a multiple of ``n_string_elements``.
    ny_band
        Elements across the band width (across the half width if ``symmetric_half``).
    nx_margin, ny_margin, nz
        Elements in each ``x`` margin, each ``y`` margin, and above / below the band.
    grading
        Ratio of the last to the first element size in every margin (``>= 1``,
        elements grow away from the band).
    band_grading
        Ratio of the widest (centre) to the narrowest (edge) element across the band
        (``>= 1``; ``1`` = uniform). Elements shrink smoothly towards the free edges, where
        the pressure jump has its square-root singularity: nodes at
        ``y = b (t - a sin(2 pi t)/(2 pi)) - b/2``, ``a = (g - 1)/(g + 1)``, ``t`` uniform.
    n_string_elements
        Number of linear string elements of the structure; every string node is a fluid
        node (``nx_band % n_string_elements == 0``).
    slit_x_ends
        Double the nodes on the support lines ``x = 0, L`` (default: single).
    slit_y_edges
        Double the nodes on the free edges ``y = +-b/2`` (default: doubled).
    symmetric_half
        Mesh only ``y >= 0``; the plane ``y = 0`` is face ``"y-"`` with the natural
        (Neumann, symmetry) condition. All integrals (volume, areas, ``S``) are then
        those of the half model; multiply structural loads / added masses by
        :attr:`symmetry_factor` ``= 2``.

    Attributes
    ----------
    nodes
        Node coordinates, shape ``(n_nodes, 3)``; grid nodes first, then upper copies.
    hexes
        Element connectivity, shape ``(n_elements, 8)``, standard trilinear order.
    node_ijk
        Grid indices ``(i, j, k)`` of every node (copies share them).
    hex_ijk
        Grid indices of the lower-left-bottom corner of every element.
    upper_copy
        For every grid node the index of its upper copy, or ``-1`` if it is single.
    is_upper_copy
        Boolean mask over the nodes: ``True`` for the appended upper copies.
    x, y, z
        The grid lines.
    """

    length: float = 2.4
    width: float = 0.47
    x_margin: float = 0.5
    y_margin: float = 0.5
    z_extent: float = 1.0
    nx_band: int = 12
    ny_band: int = 1
    nx_margin: int = 3
    ny_margin: int = 4
    nz: int = 7
    grading: float = 3.0
    band_grading: float = 1.0
    n_string_elements: int = 12
    slit_x_ends: bool = False
    slit_y_edges: bool = True
    symmetric_half: bool = False

    x: np.ndarray = field(init=False, repr=False, compare=False)
    y: np.ndarray = field(init=False, repr=False, compare=False)
    z: np.ndarray = field(init=False, repr=False, compare=False)
    nodes: np.ndarray = field(init=False, repr=False, compare=False)
    hexes: np.ndarray = field(init=False, repr=False, compare=False)
    node_ijk: np.ndarray = field(init=False, repr=False, compare=False)
    hex_ijk: np.ndarray = field(init=False, repr=False, compare=False)
    upper_copy: np.ndarray = field(init=False, repr=False, compare=False)
    is_upper_copy: np.ndarray = field(init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    def __post_init__(self) -> None:
        self._validate()
        g = self.grading
        # Grid lines: margins graded away from the band (finest element at the band).
        xm = graded_coordinates(self.x_margin, self.nx_margin, g)
        x = np.concatenate(
            (-xm[::-1], np.linspace(0.0, self.length, self.nx_band + 1)[1:-1], self.length + xm)
        )
        half_b = 0.5 * self.width
        ym = graded_coordinates(self.y_margin, self.ny_margin, g)
        if self.symmetric_half:
            y = np.concatenate((self._band_y(0.5, self.ny_band)[:-1], half_b + ym))
        else:
            y = np.concatenate(
                (-half_b - ym[::-1], self._band_y(0.0, self.ny_band)[1:-1], half_b + ym)
            )
        zm = graded_coordinates(self.z_extent, self.nz, g)
        z = np.concatenate((-zm[::-1], zm[1:]))
        nx, ny, nzt = x.size - 1, y.size - 1, z.size - 1

        # Grid nodes, i fastest: id = (k * (ny + 1) + j) * (nx + 1) + i.
        kk, jj, ii = np.meshgrid(np.arange(nzt + 1), np.arange(ny + 1), np.arange(nx + 1),
                                 indexing="ij")
        ijk = np.stack((ii.ravel(), jj.ravel(), kk.ravel()), axis=1)
        n_grid = ijk.shape[0]

        # Doubled nodes on the slit (plane k = nz).
        i0, i1 = self.nx_margin, self.nx_margin + self.nx_band
        j0, j1 = self._band_j_range()
        i, j, k = ijk.T
        in_x = (i > i0) & (i < i1) if not self.slit_x_ends else (i >= i0) & (i <= i1)
        if self.symmetric_half:
            # j = 0 is the centre line y = 0 (inside the band); only the edge is optional.
            in_y = (j >= j0) & ((j < j1) | (self.slit_y_edges & (j == j1)))
        else:
            in_y = (j > j0) & (j < j1) if not self.slit_y_edges else (j >= j0) & (j <= j1)
        doubled = (k == self.nz) & in_x & in_y
        n_double = int(doubled.sum())
        upper_copy = np.full(n_grid, -1, dtype=np.int64)
        upper_copy[doubled] = n_grid + np.arange(n_double)
        node_ijk = np.concatenate((ijk, ijk[doubled]), axis=0)
        nodes = np.stack((x[node_ijk[:, 0]], y[node_ijk[:, 1]], z[node_ijk[:, 2]]), axis=1)

        # Elements, i fastest; connectivity from the corner index and the local offsets.
        ek, ej, ei = np.meshgrid(np.arange(nzt), np.arange(ny), np.arange(nx), indexing="ij")
        hex_ijk = np.stack((ei.ravel(), ej.ravel(), ek.ravel()), axis=1)
        corner = hex_ijk[:, None, :] + HEX_OFFSETS[None, :, :]  # (n_el, 8, 3)
        hexes = (corner[..., 2] * (ny + 1) + corner[..., 1]) * (nx + 1) + corner[..., 0]
        # Elements above the band (corner k >= nz) use the upper copy of doubled nodes.
        above = (hex_ijk[:, 2] >= self.nz)[:, None]
        remap = upper_copy[hexes]
        hexes = np.where(above & (remap >= 0), remap, hexes)

        object.__setattr__(self, "x", _readonly(x))
        object.__setattr__(self, "y", _readonly(y))
        object.__setattr__(self, "z", _readonly(z))
        object.__setattr__(self, "nodes", _readonly(nodes))
        object.__setattr__(self, "hexes", _readonly(hexes))
        object.__setattr__(self, "node_ijk", _readonly(node_ijk))
        object.__setattr__(self, "hex_ijk", _readonly(hex_ijk))
        object.__setattr__(self, "upper_copy", _readonly(upper_copy))
        is_upper = np.zeros(nodes.shape[0], dtype=bool)
        is_upper[n_grid:] = True
        object.__setattr__(self, "is_upper_copy", _readonly(is_upper))

    def _band_y(self, t0: float, n: int) -> np.ndarray:
        """Node positions across the band for ``t`` in ``[t0, 1]`` (``n`` elements)."""
        a = (self.band_grading - 1.0) / (self.band_grading + 1.0)
        t = np.linspace(t0, 1.0, n + 1)
        return self.width * (t - a * np.sin(2.0 * np.pi * t) / (2.0 * np.pi) - 0.5)

    def _validate(self) -> None:
        for name in ("length", "width", "y_margin", "z_extent"):
            _check_positive(name, getattr(self, name))
        _check_positive("x_margin", self.x_margin, allow_zero=True)
        for name, lo in (("nx_band", 1), ("ny_band", 1), ("ny_margin", 1), ("nz", 1),
                         ("nx_margin", 0), ("n_string_elements", 1)):
            _check_int(name, getattr(self, name), lo)
        if (self.x_margin == 0) != (self.nx_margin == 0):
            raise ParameterError(
                "nx_margin must be 0 exactly when x_margin == 0, got "
                f"x_margin={self.x_margin!r}, nx_margin={self.nx_margin!r}"
            )
        if self.nx_band % self.n_string_elements:
            raise ParameterError(
                f"nx_band ({self.nx_band}) must be an integer multiple of n_string_elements "
                f"({self.n_string_elements}) so that string nodes are fluid nodes"
            )
        for name in ("grading", "band_grading"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 1.0):
                raise ParameterError(f"{name} must be finite and >= 1, got {value!r}")

    def _band_j_range(self) -> tuple[int, int]:
        """Grid indices ``j`` of the first and last band node across the width."""
        if self.symmetric_half:
            return 0, self.ny_band
        return self.ny_margin, self.ny_margin + self.ny_band

    # ------------------------------------------------------------------ presets
    @classmethod
    def refined(cls, **overrides: object) -> BoxMesh:
        """The default box with every element halved (about 7x the fluid DOFs).

        Parameters
        ----------
        **overrides
            Any field of :class:`BoxMesh`, applied after the refined resolution.

        Returns
        -------
        BoxMesh
            ``nx_band=24, ny_band=2, nx_margin=6, ny_margin=8, nz=14`` (20 456 DOFs with
            the default geometry).
        """
        base = cls(**{k: v for k, v in overrides.items()
                      if k not in ("nx_band", "ny_band", "nx_margin", "ny_margin", "nz")})
        params = dict(nx_band=2 * base.nx_band, ny_band=2 * base.ny_band,
                      nx_margin=2 * base.nx_margin, ny_margin=2 * base.ny_margin, nz=2 * base.nz)
        params.update(overrides)
        return dataclasses.replace(base, **params)

    # ------------------------------------------------------------------ sizes
    @property
    def n_nodes(self) -> int:
        """Number of fluid nodes = fluid pressure DOFs (double nodes counted twice)."""
        return int(self.nodes.shape[0])

    @property
    def n_elements(self) -> int:
        """Number of hexahedra."""
        return int(self.hexes.shape[0])

    @property
    def n_doubled(self) -> int:
        """Number of doubled (slit) nodes."""
        return int(self.is_upper_copy.sum())

    @property
    def shape(self) -> tuple[int, int, int]:
        """Elements along ``x``, ``y``, ``z``."""
        return self.x.size - 1, self.y.size - 1, self.z.size - 1

    @property
    def volume(self) -> float:
        """Volume of the meshed box [m^3]."""
        return float(np.ptp(self.x) * np.ptp(self.y) * np.ptp(self.z))

    @property
    def symmetry_factor(self) -> float:
        """``2`` for the half model (multiply loads/added masses by it), else ``1``."""
        return 2.0 if self.symmetric_half else 1.0

    @property
    def refinement(self) -> int:
        """Fluid elements per string element along the span."""
        return self.nx_band // self.n_string_elements

    @property
    def string_x(self) -> np.ndarray:
        """Positions of the ``n_string_elements + 1`` string nodes (supports included)."""
        return np.linspace(0.0, self.length, self.n_string_elements + 1)

    # ------------------------------------------------------------------ faces
    def face_area(self, which: str) -> float:
        """Area of the outer face ``which`` [m^2]."""
        axis, _ = self._face_key(which)
        spans = [np.ptp(self.x), np.ptp(self.y), np.ptp(self.z)]
        return float(np.prod([s for a, s in enumerate(spans) if a != axis]))

    def _face_key(self, which: str) -> tuple[int, int]:
        if which not in _FACE_AXIS:
            raise ParameterError(f"face must be one of {FACE_NAMES}, got {which!r}")
        return _FACE_AXIS[which]

    def boundary_faces(self, which: str) -> np.ndarray:
        """Quads of the outer face ``which``, oriented with the outward normal.

        Parameters
        ----------
        which
            One of ``"x-", "x+", "y-", "y+", "z-", "z+"`` (``"y-"`` is the symmetry plane
            ``y = 0`` of a half model).

        Returns
        -------
        numpy.ndarray
            Node indices, shape ``(n_quads, 4)``, counter-clockwise seen from outside
            (taken from the element connectivity, so upper copies are used where a face
            touches the slit).
        """
        axis, side = self._face_key(which)
        last = self.shape[axis] - 1
        sel = self.hex_ijk[:, axis] == (last if side else 0)
        return self.hexes[sel][:, _LOCAL_FACES[which]]

    @staticmethod
    def outward_normal(which: str) -> np.ndarray:
        """Unit outward normal of the outer face ``which``."""
        return np.array(_NORMALS[which])

    def band_faces(self, side: str) -> InterfaceFaces:
        """Interface quads of the band on the ``"upper"`` or ``"lower"`` side.

        Parameters
        ----------
        side
            ``"upper"``: faces of the elements above the band (upper copies), normal
            ``-e_z``; ``"lower"``: faces of the elements below, normal ``+e_z``. The normal
            is the outward normal of the fluid ([KL09] Eq. 8).

        Returns
        -------
        InterfaceFaces
            Quads over the band rectangle ``[0, L] x [-b/2, b/2]`` (half model: ``y >= 0``)
            and the fluid normal.
        """
        i0, i1 = self.nx_margin, self.nx_margin + self.nx_band
        j0, j1 = self._band_j_range()
        ie, je, ke = self.hex_ijk.T
        on_band = (ie >= i0) & (ie < i1) & (je >= j0) & (je < j1)
        if side == "upper":
            sel = on_band & (ke == self.nz)
            return InterfaceFaces(self.hexes[sel][:, _LOCAL_FACES["z-"]], np.array([0.0, 0, -1]))
        if side == "lower":
            sel = on_band & (ke == self.nz - 1)
            return InterfaceFaces(self.hexes[sel][:, _LOCAL_FACES["z+"]], np.array([0.0, 0, 1]))
        raise ParameterError(f"side must be 'upper' or 'lower', got {side!r}")

    def band_node_mask(self) -> np.ndarray:
        """Boolean mask of the nodes (both copies) lying on the band rectangle."""
        i0, i1 = self.nx_margin, self.nx_margin + self.nx_band
        j0, j1 = self._band_j_range()
        i, j, k = self.node_ijk.T
        return (k == self.nz) & (i >= i0) & (i <= i1) & (j >= j0) & (j <= j1)

    def mirror(self, axis: str) -> np.ndarray | None:
        """Node permutation of the reflection ``z -> -z`` or ``y -> -y`` (None if absent).

        The slit's two copies swap under ``z -> -z`` (the upper face is the mirror
        image of the lower one). ``y``: only for the full (not half) model.
        """
        nx, ny, nzt = self.shape
        i, j, k = self.node_ijk.T
        if axis == "z":
            ti, tj, tk = i, j, nzt - k
        elif axis == "y" and not self.symmetric_half:
            ti, tj, tk = i, ny - j, k
        elif axis == "y":
            return None
        else:
            raise ParameterError(f"mirror axis must be 'y' or 'z', got {axis!r}")
        target = (tk * (ny + 1) + tj) * (nx + 1) + ti  # grid node of the image
        up = self.upper_copy[target]
        if axis == "z":
            # on the slit a lower copy maps to its upper copy; an upper copy's grid-node
            # image is already the lower copy
            lower = (k == self.nz) & ~self.is_upper_copy & (up >= 0)
            target = np.where(lower, up, target)
        else:
            target = np.where(self.is_upper_copy, up, target)
        if np.any(target < 0) or np.unique(target).size != target.size:
            return None  # not a symmetry of this mesh
        return target

    def summary(self) -> dict[str, object]:
        """Mesh parameters and sizes, for archives (``metadata()``)."""
        d: dict[str, object] = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init
        }
        d.update(n_nodes=self.n_nodes, n_elements=self.n_elements, n_doubled=self.n_doubled,
                 volume=self.volume)
        return d
