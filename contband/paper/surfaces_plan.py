"""[KL09] §4.3, Figs. 6-9: what the surfaces section computes, per model and resolution.

The Fig. 9 points, the amplitude window, the speed grids and the Fig. 7 / Fig. 8 levels,
the :class:`Plan` of each model in each mode (:func:`plans`) and the text of a harmonic
control and of a model's mesh (the settings of every value). The computation is
:mod:`contband.paper.surfaces_compute`, the section :mod:`contband.paper.surfaces`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

#: Fig. 9: velocities and the two amplitudes drawn at each (1e-4 stands for "A/L ~ 0").
FIG9 = ((0.0, (1e-4, 0.01)), (0.6, (1e-4, 0.01)), (0.99, (1e-4, 0.01)), (1.4, (0.0078, 0.01)))
#: A backbone whose frequency leaves (0, F_SUSPECT] inside the amplitude window is not the
#: fundamental's (before the physical mode was followed above V = 1, issue 8, spurious
#: starts at F = 13.5 ... 44 came out here): reported as suspect, left out of figures and
#: level sets.
F_SUSPECT = 5.0
#: Rows of a level-set comparison differing by more than this (relative) at equal H are
#: another solution (another sheet of the multivalued surface), not an error.
SAME_SHEET = 1e-8
#: The amplitude window of every backbone (A/L), as in [KL09] Figs. 6-8.
AMPLITUDE_MAX = 0.01
#: The amplitude whose nonlinear critical speed (smallest F in Fig. 8) is the value of
#: ``fig8_critical_speed`` (its direct continuation reaches V = 1.5 in vacuum and in air).
FIG8_CRITICAL = 0.005

#: The full grid of the studies: 34 speeds, sub- and supercritical.
GRID_FULL = tuple(float(v) for v in np.round(np.r_[np.arange(0.0, 0.951, 0.05), 0.97, 0.99,
                                                    1.01, 1.03, np.arange(1.05, 1.501, 0.05)], 4))
GRID_DEFAULT = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 0.99, 1.01, 1.03, 1.05, 1.1, 1.2, 1.3,
                1.4, 1.5)
GRID_QUICK = (0.0, 0.6, 0.65, 0.99, 1.4)
#: The subcritical frequency levels of Fig. 7 (default and full): the family from low
#: amplitude at high speed up to the linear F(V = 0) (vacuum 1.003, air 0.279) and above
#: it, where a curve starts at V = 0 at finite amplitude; air: the paper's limit 0.221.
FIG7_VACUUM = (0.2, 0.4, 0.6, 0.8, 0.95, 1.05, 1.1)
FIG7_AIR = (0.1, 0.15, 0.2, 0.221, 0.25, 0.27, 0.29, 0.31)


# -- what is computed -----------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    """What the surface part of one model computes, at one resolution.

    Attributes
    ----------
    label
        ``"vacuum"`` (``VacuumString``) or ``"air"`` (``BandInAir``).
    velocities
        Speeds of the backbones (the Fig. 9 speeds are added).
    n_elements, mesh_level
        String elements; fluid mesh level (air only).
    control
        Harmonic control of every continuation: ``harmonics`` and ``eps2`` or ``tol``.
    check
        The other harmonic control (``eps2`` where ``control`` has ``tol`` and vice versa),
        applied to the backbones at ``check_velocities``: what H each criterion needs.
    fig7
        ``(F, (V0, V1))``: fixed-frequency levels and the window of their direct continuation.
    fig8, fig8_range
        Fixed-amplitude levels and the window of their direct continuation.
    max_points
        Points per backbone (``None``: the library's default).
    supercritical_harmonics
        H of the rotating-wave-started backbone at V = 1.4 (air), where the linear
        fundamental does not exist.
    mode
        The resolution mode it belongs to (:func:`plans`).
    """

    label: str
    velocities: tuple[float, ...]
    n_elements: int
    mesh_level: int = 1
    control: dict = field(default_factory=dict)
    check: dict = field(default_factory=dict)
    check_velocities: tuple[float, ...] = ()
    fig7: tuple = ()
    fig8: tuple[float, ...] = ()
    fig8_range: tuple[float, float] = (0.0, 1.5)
    max_points: int | None = None
    supercritical_harmonics: int = 8
    mode: str = ""

    def system(self):
        """The model: ``VacuumString`` or ``BandInAir`` (decomposed, default fluid mesh)."""
        from contband.systems.fluid.band import BandInAir
        from contband.systems.string.vacuum import VacuumString

        if self.label == "vacuum":
            return VacuumString(n_elements=self.n_elements)
        return BandInAir(n_elements=self.n_elements, mesh_level=self.mesh_level)

    def grid(self) -> np.ndarray:
        """The backbone speeds: ``velocities`` and the Fig. 9 speeds, sorted."""
        extra = [v for v, _ in FIG9]
        return np.unique(np.round(np.r_[np.asarray(self.velocities, float), extra], 10))

    def backbone_kwargs(self) -> dict:
        """Keyword arguments of every backbone."""
        kw = dict(self.control)
        if self.max_points is not None:
            kw["max_points"] = self.max_points
        return kw


def control_text(control: dict) -> str:
    """A harmonic control as text: "H = 4 (fixed)", "H adaptive 4..32, eps2 = 0.1", ..."""
    h = control.get("harmonics", "auto")
    if h != "auto":
        return f"H = {h} (fixed)"
    lo, hi = control.get("h_range", (4, 32))
    if control.get("eps2") is not None:
        return f"H adaptive {lo}..{hi} by [KL09]'s eps2 = {control['eps2']:g}"
    return f"H adaptive {lo}..{hi} by the accuracy contract tol = {control.get('tol', 1e-4):g}"


def model_text(system) -> str:
    """Mesh of a model: string elements, and fluid formulation, mesh and size in air."""
    s = f"{system.p['n_elements']} string elements"
    if hasattr(system, "n_fluid"):
        p = system.p
        mesh = p["fluid_mesh"] if p["mesh_level"] >= 1 else "coarse"
        s += (f", {p['formulation']} fluid, {mesh} fluid mesh level {p['mesh_level']} "
              f"({system.n_fluid} fluid DOFs), radiation {p['radiation']}")
    return s


def plans(mode: str) -> dict[str, Plan]:
    """The vacuum and air plans of a resolution mode (``quick``, ``default``, ``full``).

    See :func:`_plans` for what each mode computes.
    """
    return {lab: dataclasses.replace(p, mode=mode) for lab, p in _plans(mode).items()}


def _plans(mode: str) -> dict[str, Plan]:
    """The plans of each mode.

    quick: 6 elements, fluid level 0, H = 4 fixed, five speeds, one level of each figure
    (a few seconds). default: 12 elements (the paper's), fluid level 1, [KL09]'s
    eps2 = 0.1, sixteen speeds (measured: eps2 = 0.1 is several times cheaper than
    tol = 1e-4, which at V = 0.99 in air takes a minute and misses the tolerance with 32
    harmonics). full: the studies' 34 speeds, every level of the studies, tol = 1e-4.
    """
    eps2 = dict(harmonics="auto", eps2=0.1)
    tol = dict(harmonics="auto", tol=1e-4)
    if mode == "quick":
        common = dict(velocities=GRID_QUICK, n_elements=6, mesh_level=0,
                      control=dict(harmonics=4), check=eps2, check_velocities=(0.6,),
                      fig8_range=(0.6, 0.99), supercritical_harmonics=4)
        return {"vacuum": Plan("vacuum", fig7=((0.7, (0.5, 0.8)),), fig8=(0.005,), **common),
                "air": Plan("air", fig7=((0.23, (0.5, 0.8)), (0.29, (0.0, 0.5))),
                            fig8=(0.005,), **{**common, "check_velocities": ()})}
    if mode == "default":
        common = dict(velocities=GRID_DEFAULT, n_elements=12, mesh_level=1, control=eps2,
                      check=tol, max_points=150, fig8_range=(0.0, 1.5))
        sub, sup = (0.0, 0.99), (1.01, 1.5)
        return {"vacuum": Plan("vacuum", fig7=tuple((f, sub) for f in FIG7_VACUUM)
                               + ((0.2, sup), (0.5, sup)),
                               fig8=(0.005, 0.01), check_velocities=(0.0, 0.6, 0.99, 1.4),
                               **common),
                "air": Plan("air", fig7=tuple((f, sub) for f in FIG7_AIR)
                            + ((0.15, sup), (0.3, sup)),
                            fig8=(0.005, 0.0078, 0.01), check_velocities=(0.0, 0.6),
                            **common)}
    common = dict(velocities=GRID_FULL, n_elements=12, mesh_level=1, control=tol, check=eps2,
                  fig8=(0.0025, 0.005, 0.0078, 0.01), fig8_range=(0.0, 1.5))
    sub, sup = (0.0, 0.99), (1.01, 1.5)
    return {"vacuum": Plan("vacuum", fig7=tuple((f, sub) for f in FIG7_VACUUM)
                           + ((0.2, sup), (0.5, sup), (0.8, sup)),
                           check_velocities=(0.0, 0.6, 0.99, 1.4), **common),
            "air": Plan("air", fig7=tuple((f, sub) for f in FIG7_AIR + (0.12, 0.18))
                        + ((0.15, sup), (0.3, sup), (0.45, sup)),
                        check_velocities=(0.0, 0.6, 0.99), **common)}

