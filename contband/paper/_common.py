"""Small tools shared by the reproduction sections: settings text, incompressible F(V = 0)."""

from __future__ import annotations

import re

import numpy as np
import scipy.linalg as sla

from contband._core.errors import ContbandError


def fluid_text(band) -> str:
    """``"graded level 1 (3856 DOFs), rigid walls"``: the fluid mesh of a BandInAir."""
    p = band.p
    walls = "rigid walls" if p["radiation"] == "none" else f"radiation on {p['radiation']}"
    edges = "" if p["slit_edges"] == "doubled" else ", single slit edges"
    half = ", half model" if p["half_model"] == "yes" else ""
    return (f"{p['fluid_mesh']} level {p['mesh_level']} ({band.n_fluid} DOFs){edges}{half}, "
            f"{walls}")


def settings(n_elements: int, fluid: str = "vacuum", harmonics: int | str = "linear") -> str:
    """The ``Value.settings`` line: string elements, fluid mesh and level, harmonics."""
    h = harmonics if isinstance(harmonics, str) else f"H = {harmonics}"
    return f"{n_elements} string elements; {fluid}; {h}"


def f0_of_added_mass(ma_w: np.ndarray, string) -> float:
    """Fundamental F at V = 0 of ``string`` with the added mass ``ma_w`` on its w DOFs."""
    w = np.asarray(string.w_dofs)
    m = string.mass()[np.ix_(w, w)] + ma_w
    lam = sla.eigh(string.stiffness()[np.ix_(w, w)], m, eigvals_only=True)[0]
    return float(np.sqrt(lam) / string.omega_l0)


def f0_incompressible(band) -> float:
    r"""F(V = 0) of a :class:`BandInAir` with its incompressible added mass.

    :math:`M_a = \rho_fS^TH^+S` (rigid walls: radiation faces do not enter the
    incompressible limit); the air is quasi-static here (F ~ 0.28 is 6 Hz, the acoustic
    wavelength is 60 m), so this differs from the compressible coupled mode by < 3e-4.
    """
    w = np.asarray(band.string.w_dofs)
    return f0_of_added_mass(band.static_added_mass()[np.ix_(w, w)], band.string)


def why_not(exc: ContbandError, velocity: float) -> str:
    """One line for a linear mode that does not exist (from the refusal's message)."""
    msg = str(exc)
    if abs(1.0 - velocity * velocity) <= 1e-6:
        return "critical speed: the transverse stiffness T0(1 - V^2) vanishes, every F_n = 0"
    end = re.search(r"stays neutral up to V = ([0-9.]+) \(F = ([0-9.eE+-]+)\)", msg)
    if end:
        grid = "a grid-scale FE mode" if "grid-scale" in msg else "another mode"
        return (f"mode 1 leaves the imaginary axis at V = {end.group(1)} (F = {end.group(2)}) "
                f"in a collision with {grid}: flutter")
    if "grid-scale" in msg:
        return "the only candidate is a grid-scale FE mode"
    if "overdamped" in msg:
        return "mode 1 is overdamped"
    return msg.split(";")[0][:120]


def group_reasons(reasons: dict[float, str]) -> list[tuple[str, str]]:
    """``[(speeds, reason)]``: speeds with the same one-line reason listed together."""
    out: dict[str, list[float]] = {}
    for v, r in reasons.items():
        out.setdefault(r, []).append(v)
    return [(", ".join(f"{v:g}" for v in vs), r) for r, vs in out.items()]
