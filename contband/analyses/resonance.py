"""Internal resonances: which harmonic of a periodic solution drives which linear mode.

A harmonic :math:`k \\ge 2` of a solution of frequency :math:`\\omega` is resonant with a
linear mode :math:`m` when :math:`k\\omega` comes near :math:`\\omega_m` (the string's
spectrum is harmonic, :math:`F_n = n(1 - V^2)`, so every harmonic has a partner; a chain
of equal springs is nearly so for its low modes). The harmonic then grows out of the
geometric decay of the spectrum, the harmonic count must grow with it, and the branch
bends towards the other mode: a fold (a tongue of the backbone) or a branch point.

:func:`diagnose` names the pair from the solution itself: the harmonic ``k`` with the
largest share of the motion beyond the first (in the DOF-scaled norm), and the linear
mode ``m`` that carries it (the largest coefficient of the harmonic's complex shape
expanded in the linear mode shapes of :math:`M, C, K`). Projecting onto shapes rather
than matching frequencies keeps the answer right where the amplitude has detuned the
frequencies (the band at V = 0.8: :math:`5\\omega` is 23 % above the linear
:math:`\\omega_4` at the fold, stiffened by the mean tension).

A resonance is *unresolved* when the mesh cannot represent it: the mode is a grid-scale
FE mode (more than a quarter of its transverse energy in the upper half of the mesh's
sine spectrum, :data:`~contband.systems.linear.GRID_SCALE_LIMIT`), or the harmonic's own
shape is (the amplitude can raise the tension so far that the linear modes at the
pretension no longer say where the harmonic's wavelength lies: the band in air at
V = 1.4). Such a resonance is a property of the mesh, and :func:`refinement` names the
finer mesh to try.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

#: Largest number of DOFs for which the linear modes are computed (a dense eigenproblem of
#: twice this size); larger models get the harmonic only.
MODAL_MAX_DOF = 200

#: A harmonic with a smaller share of the motion than this (relative to the first) is not
#: called a resonance.
SHARE_MIN = 1e-3

#: Largest detuning :math:`|\ln(k\omega/\omega_m)|` of a resonance: a factor 2 either way
#: (the amplitude detunes the linear frequencies by tens of percent; a harmonic far below
#: a stiff mode, e.g. the second harmonic of the string's longitudinal motion, is a
#: quasi-static response, not a resonance).
DETUNING_MAX = math.log(2.0)


@dataclass(frozen=True)
class Resonance:
    """A harmonic of the solution and the linear mode that carries it.

    Attributes
    ----------
    harmonic
        :math:`k`.
    mode
        Linear mode :math:`m` (1-based, ascending frequency), or 0 when unknown (large
        models).
    own_mode
        The mode that carries the first harmonic (the branch's own mode).
    share
        :math:`\\|X_k\\| / \\|X_1\\|` in the DOF-scaled norm.
    frequency
        :math:`k|\\omega|` divided by the model's frequency scale.
    mode_frequency
        Linear :math:`\\omega_m` divided by the frequency scale (NaN when unknown).
    grid_scale
        The mode is a grid-scale FE mode, not a mode of the continuum.
    grid_share
        Share of the harmonic's own motion that is transverse at grid-scale wavenumbers
        (:func:`grid_share`; NaN for models without a mesh).
    refine
        The finer mesh to try, ``"name=value"`` (:func:`refinement`), or ``""``.
    """

    harmonic: int
    mode: int
    own_mode: int
    share: float
    frequency: float
    mode_frequency: float
    grid_scale: bool = False
    grid_share: float = math.nan
    refine: str = ""

    @property
    def unresolved(self) -> bool:
        """True when the mode or the harmonic's shape is at the grid scale of the mesh."""
        from contband.systems.linear import GRID_SCALE_LIMIT

        return self.grid_scale or bool(self.grid_share > GRID_SCALE_LIMIT)

    @property
    def internal(self) -> bool:
        """True when another mode than the branch's own carries a significant harmonic."""
        near = (np.isfinite(self.mode_frequency) and self.mode_frequency > 0
                and abs(math.log(self.frequency / self.mode_frequency)) <= DETUNING_MAX)
        return (self.mode != self.own_mode and self.mode > 0 and self.share >= SHARE_MIN
                and bool(near))

    def describe(self, symbol: str = "F", mesh: bool = True) -> str:
        """One line: ``harmonic 5 drives mode 4 (5F = 2.303, linear F_4 = 1.871; ...)``.

        With ``mesh``, an unresolved resonance says so and names the finer mesh.
        """
        k, m = self.harmonic, self.mode
        if m <= 0:
            text = (f"harmonic {k} grows ({100 * self.share:.3g} % of the first; "
                    f"{k}{symbol} = {self.frequency:.4g})")
        else:
            text = (f"harmonic {k} drives mode {m} ({k}{symbol} = {self.frequency:.4g}, "
                    f"linear {symbol}_{m} = {self.mode_frequency:.4g}; harmonic {k} is "
                    f"{100 * self.share:.3g} % of the first)")
        if mesh and self.unresolved:
            text += f"; {self.mesh_text()}: {self.advice()}"
        return text

    def mesh_text(self) -> str:
        """Why the resonance is unresolved: ``mode 4 is a grid-scale mode of the mesh``."""
        if self.grid_scale:
            return f"mode {self.mode} is a grid-scale mode of the mesh"
        return (f"harmonic {self.harmonic} is at the grid scale of the mesh "
                f"({100 * self.grid_share:.0f} % of its energy above half the mesh "
                "wavenumber)")

    def advice(self) -> str:
        """How to resolve the resonance: the finer mesh, as option and CLI option."""
        if not self.refine:
            return "refine it"
        return f"refine it ({self.refine}, CLI --set {self.refine})"

    def record(self) -> dict:
        """The diagnosis as plain values (branch settings, archives)."""
        return {"harmonic": self.harmonic, "mode": self.mode, "own_mode": self.own_mode,
                "share": self.share, "frequency": self.frequency,
                "mode_frequency": self.mode_frequency, "grid_scale": self.grid_scale,
                "grid_share": self.grid_share, "refine": self.refine}


def harmonic_shares(X: np.ndarray, dof_scale) -> np.ndarray:
    """:math:`\\|X_k\\|/\\|X_1\\|`, :math:`k = 0 \\dots H` (DOF-scaled); ``X`` is ``(2H+1, n)``."""
    d = 1.0 / np.asarray(dof_scale, dtype=float)
    Xw = np.asarray(X, dtype=float) * d
    h = (Xw.shape[0] - 1) // 2
    norms = np.empty(h + 1)
    norms[0] = np.linalg.norm(Xw[0])
    norms[1:] = np.hypot(np.linalg.norm(Xw[1::2], axis=1), np.linalg.norm(Xw[2::2], axis=1))
    first = norms[1] if h >= 1 else 0.0
    return norms / first if first > 0 else np.full(h + 1, math.nan)


def modal_basis(system, cache: dict | None = None):
    """``(omega, shapes, grid)`` of the linear modes of ``system``, or None (too large).

    Cached in ``cache`` by the model's parameters.
    """
    key = ("modes", type(system).__name__, tuple(sorted(
        (k, v) for k, v in system.p.items() if isinstance(v, (int, float, str)))))
    if cache is not None and key in cache:
        return cache[key]
    out = None
    if system.n_dof <= MODAL_MAX_DOF:
        from contband.systems.linear import GRID_SCALE_LIMIT, linear_modes

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # flutter or poorly resolved modes: named below
            try:
                lm = linear_modes(system, system.n_dof)
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                lm = None
        if lm is not None and lm.omega.size:
            grid = (np.zeros(lm.omega.size, bool) if lm.grid_scale is None
                    else np.asarray(lm.grid_scale) > GRID_SCALE_LIMIT)
            out = (lm.omega, lm.shapes, grid)
    if cache is not None:
        cache[key] = out
    return out


def refinement(system) -> str:
    """``"name=value"``: the model's mesh parameter doubled, or ``""`` (no mesh).

    A grid-scale mode of a mesh of N elements sits at half its relative wavenumber on 2N
    and is resolved there or moves far above the harmonic that drove it (the string at
    V = 0.8: the 1:5 resonance of the 12-element mesh with its grid-scale mode 4 is gone
    on 24 elements). Sine Galerkin models keep an odd count (mid-span is a DOF).
    """
    p = getattr(system, "p", {})
    for name in ("n_elements", "n_modes"):
        n = p.get(name)
        if isinstance(n, (int, np.integer)) and not isinstance(n, bool):
            return f"{name}={2 * int(n) + (name == 'n_modes' and int(n) % 2)}"
    return ""


def grid_share(system, z: np.ndarray) -> float:
    """Share of the (complex) DOF shape ``z`` that is transverse motion at grid scale.

    The model's ``grid_scale_fraction`` (strings), or its string's on the string DOFs (a
    band in air), of the transverse energy, times the transverse part of the shape in the
    DOF-scaled norm (a harmonic that is mostly longitudinal motion, e.g. the 2nd of a
    string, is not called grid-scale for a few nodes of transverse noise); NaN for models
    without a mesh.
    """
    string = system if hasattr(system, "grid_scale_fraction") else getattr(system, "string",
                                                                           None)
    fraction = getattr(string, "grid_scale_fraction", None)
    if fraction is None:
        return math.nan
    zs = np.asarray(z)[:string.n_dof]
    scaled = np.abs(zs / np.asarray(string.dof_scale(), dtype=float)) ** 2
    total = float(scaled.sum())
    if total == 0.0:
        return 0.0
    return float(fraction(zs)) * float(scaled[string.w_dofs].sum()) / total


def _dominant_mode(shapes: np.ndarray, z: np.ndarray) -> int:
    """Index of the mode with the largest coefficient of ``z`` in the (complex) shapes."""
    c = np.linalg.lstsq(shapes, z, rcond=None)[0]
    return int(np.argmax(np.abs(c) * np.linalg.norm(shapes, axis=0)))


def diagnose(system, X: np.ndarray, omega: float, own_mode: int | None = None,
             cache: dict | None = None) -> Resonance | None:
    """The harmonic :math:`k \\ge 2` with the largest share and the mode that carries it.

    ``X`` are the coefficients ``(2H + 1, n_dof)`` of a solution of angular frequency
    ``omega``; ``own_mode`` the branch's mode (default: the mode carrying the first
    harmonic). None when the solution has fewer than two harmonics or no motion.
    """
    shares = harmonic_shares(X, system.dof_scale())
    if shares.size < 3 or not np.all(np.isfinite(shares)):
        return None
    k = int(np.argmax(shares[2:]) + 2)
    scale = system.frequency_scale()
    basis = modal_basis(system, cache)
    freq = k * abs(float(omega)) / scale
    z = lambda j: X[2 * j - 1] - 1j * X[2 * j]  # noqa: E731 - complex harmonic j
    mesh = dict(grid_share=grid_share(system, z(k)), refine=refinement(system))
    if basis is None:
        return Resonance(k, 0, own_mode or 0, float(shares[k]), freq, math.nan, **mesh)
    w, shapes, grid = basis
    m = _dominant_mode(shapes, z(k))
    own = own_mode if own_mode is not None else _dominant_mode(shapes, z(1)) + 1
    return Resonance(k, m + 1, int(own), float(shares[k]), freq, float(w[m] / scale),
                     bool(grid[m]), **mesh)


def _complex_harmonics(X: np.ndarray) -> np.ndarray:
    """``(H, n)``: :math:`a_k - i b_k` of every harmonic ``k = 1 .. H`` and DOF."""
    return X[1::2] - 1j * X[2::2]


def resonance_jump(problem, point, new) -> str | None:
    """Why the step from ``point`` to ``new`` jumped over a resonance, or None.

    A harmonic component :math:`z_{k,j} = a_{k,j} - i b_{k,j}` (:math:`k \\ge 2`, DOF
    :math:`j`) of at least :data:`SHARE_MIN` of the first harmonic that grows along the
    tangent at ``point`` (its modulus increases) but points the other way at ``new``
    (:math:`\\mathrm{Re}(\\bar z_0 z_1) < 0`) cannot have got there smoothly within the
    step: the step crossed the resonance of that harmonic, where it changes sign through
    a pole, jumping over the narrow tongue of the branch around it. A component passing
    through zero shrinks first and is not flagged. The continuer retries with a smaller
    step, which resolves the tongue (and its fold) instead.
    """
    if point.u.size != new.u.size or not np.isfinite(point.lam):
        return None
    n = problem.size
    hb = problem.hb_at(point.lam)
    d = 1.0 / np.asarray(hb.system.dof_scale(), dtype=float)

    def harmonics(u, lam):
        return _complex_harmonics(hb.coefficients(problem.state(u, lam)[0]) * d)

    z0, z1 = harmonics(point.u, point.lam), harmonics(new.u, new.lam)
    if z0.shape[0] < 2:
        return None
    first = np.linalg.norm(z0[0])
    big = np.abs(z0) >= SHARE_MIN * first
    big[0] = False  # the first harmonic carries the branch
    if first == 0.0 or not big.any():
        return None
    eps = 1e-6  # the tangent is a unit vector in the weighted norm
    dz = harmonics(point.u + eps * point.tangent[:n], point.lam + eps * point.tangent[-1]) - z0
    hit = big & ((np.conj(z0) * dz).real > 0.0) & ((np.conj(z0) * z1).real < 0.0)
    if not hit.any():
        return None
    k, _ = np.unravel_index(np.argmax(np.where(hit, np.abs(z0), 0.0)), z0.shape)
    return (f"harmonic {k + 1} changed sign against the tangent (the step passed its "
            "resonance)")
