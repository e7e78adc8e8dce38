r"""The rotating-wave free vibration of a moving string above the critical speed.

A travelling (complex) mode :math:`w = \mathrm{Re}(\varphi e^{i\omega t})` keeps
:math:`\int w_x^2dx` nearly constant in time, so the Kirchhoff tension is constant,
:math:`T = T_0 + \tfrac{EA}{4L}\int|\varphi_x|^2dx`, and the motion is the *linear* mode
of the string at tension T (speed :math:`V_T = V\sqrt{T_0/T}`) with the incompressible
added mass of the air, if any (:class:`~contband.systems.fluid.band.BandInAir`). The
physics of one model family on plain matrices (:mod:`contband.systems.modal`): the start
of :func:`~contband.analyses.supercritical.supercritical_backbone` and an independent
check of it (docs/supercritical.md).
"""

from __future__ import annotations

import math

import numpy as np

from contband._core import scope, threads
from contband._core.errors import NoSolutionError, ParameterError
from contband.systems._base import System


def _string_and_added_mass(system: System):
    """The string of a model and the incompressible added mass it carries (or None)."""
    if hasattr(system, "static_added_mass"):
        return system.string, system.static_added_mass()  # type: ignore[attr-defined]
    if hasattr(system, "grid_scale_fraction") and hasattr(system, "element_length"):
        return system, None
    raise ParameterError(f"model '{system.name}' is not a finite-element string model")


@threads.managed
def rotating_wave_branch(system: System, mode: int = 1, max_step: float = 0.01) -> dict:
    r"""The whole rotating-wave branch of mode ``mode`` at a supercritical speed (arrays).

    At a fixed transport speed :math:`v` the tension enters the linear problem only through
    :math:`K = (T - mv^2)\Lambda` (:math:`G = 2mv\,S` does not change), so the linear mode
    at the raised tension :math:`T` is followed in T (:func:`~contband.systems.linear.
    follow_mode`) from :math:`V_T = 1.001` (:math:`T = mv^2/1.001^2`, where the modes are
    numbered as in :func:`~contband.systems.linear.string_mode`) down to :math:`T_0`. At
    each T the mode (with the model's incompressible added mass) is scaled to the amplitude
    that produces T,

    .. math:: T - T_0 = \frac{EA}{4L}A^2\int_0^L|\hat\varphi_x|^2dx,
              \qquad \hat\varphi = \varphi/\varphi(L/2),

    the time average of the Kirchhoff tension, which is constant in time for a travelling
    wave. Returns ``tension``, ``velocity_T``, ``amplitude`` (A/L), ``F`` (model units),
    ``shapes`` (rows, :math:`\hat\varphi` on the string DOFs) and ``end`` (why the branch
    stops before :math:`T_0`, "" if it reaches it: then it ends in the linear mode at
    A = 0).

    The branch is computed once per run (:mod:`contband._core.scope`) for equal
    parameters: a study that asks for several amplitudes of one model traces it once.
    """
    try:
        key = ("rotating wave branch", type(system).__qualname__,
               tuple(sorted(system.p.items())), int(mode), float(max_step))
        hash(key)
    except TypeError:  # parameters that do not hash (arrays): not kept
        return _branch(system, mode, max_step)
    return scope.cached(key, lambda: _branch(system, mode, max_step))


def _branch(system: System, mode: int, max_step: float) -> dict:
    """:func:`rotating_wave_branch`, computed."""
    from contband.systems.modal import follow_mode

    string, ma = _string_and_added_mass(system)
    t0, vel = float(string.p["tension"]), float(string.p["velocity"])
    if vel <= 1.0:
        raise ParameterError(f"the rotating-wave branch is supercritical; got velocity = {vel}")
    ea, length, h = string.axial_stiffness, float(string.p["length"]), string.element_length
    w = np.asarray(string.w_dofs)
    m = string.mass()[np.ix_(w, w)] + (0.0 if ma is None else ma[np.ix_(w, w)])
    g = string.damping()[np.ix_(w, w)]
    g = 0.5 * (g - g.T)
    lap = string.stiffness()[np.ix_(w, w)] / (t0 * (1.0 - vel * vel))  # Lambda
    mv2 = vel * vel * t0
    mid = string.mid_span_dof // 2  # index of the mid-span node among the w DOFs
    rows = []

    def record(t, lam, vec):
        full = np.concatenate([[0.0], vec / vec[mid], [0.0]])
        integral = float(np.sum(np.abs(np.diff(full)) ** 2) / h)
        a = math.sqrt(max(4.0 * length * (t - t0), 0.0) / (ea * integral)) / length
        rows.append((t, a, lam.imag, vec / vec[mid]))

    t_hi = mv2 / (1.0 + 1e-3) ** 2
    tr = follow_mode(lambda t: (m, g, (t - mv2) * lap), t_hi, t0, mode,
                     max_step=max_step * (t_hi - t0), min_step=1e-6 * (t_hi - t0),
                     scale=string.omega_l0, record=record)
    t, a, om, shapes = (np.array(c) for c in zip(*rows))
    phi = np.zeros((len(rows), string.n_dof), complex)
    phi[:, w] = shapes

    def evaluate(tension, k):
        """(A/L, omega, shape) at ``tension``, the mode matched to branch point ``k``."""
        from contband.systems.modal import neutral_modes

        lam, vec, _ = neutral_modes(m, g, (tension - mv2) * lap, 1e-8,
                                     near=1j * om[k])
        j = int(np.argmax(np.abs(vec.conj().T @ shapes[k]) / np.linalg.norm(shapes[k])))
        record(tension, lam[j], vec[:, j])
        tt, aa, oo, ss = rows.pop()
        out = np.zeros(string.n_dof, complex)
        out[w] = ss
        return aa, oo, out


    return {"tension": t, "velocity_T": vel * np.sqrt(t0 / t), "amplitude": a,
            "F": om / system.frequency_scale(), "shapes": phi,
            "end": "" if tr.reached else tr.reason, "evaluate": evaluate}


@threads.managed
def rotating_wave_estimate(system: System, amplitude: float, mode: int = 1) -> dict:
    """The estimate of :func:`contband.rotating_wave`, without its argument checks.

    Its returns and errors are documented there.
    """
    br = rotating_wave_branch(system, mode)
    a = br["amplitude"]
    a_max, a_min = float(a[0]), (float(a[-1]) if br["end"] else 0.0)
    vel = float(system.p["velocity"])
    if not a_min < amplitude < a_max:
        raise NoSolutionError(
            f"no rotating-wave free vibration of mode {mode} at velocity = {vel:g} with A/L = "
            f"{amplitude:g}: it exists for {a_min:.4g} < A/L < {a_max:.4g} (at the upper end "
            "the tension reaches m v^2 and F -> 0; "
            + ("at the lower end the linear mode at the effective speed is lost on this mesh: "
               + br["end"] + ")" if br["end"] else "at A -> 0 it is the linear mode)"))
    k = int(np.searchsorted(-a, -amplitude))  # a decreases along the branch
    ev = br["evaluate"]
    t_lo, t_hi = float(br["tension"][k]), float(br["tension"][k - 1])
    from scipy.optimize import brentq  # scipy.optimize costs 0.1 s at import: when used

    t = brentq(lambda x: ev(x, k)[0] - amplitude, t_lo, t_hi, xtol=1e-12 * t_hi,
               rtol=1e-12)
    _, omega, phi = ev(t, k)
    omega = float(omega)
    return {"tension": t, "velocity_T": vel * math.sqrt(system.p["tension"] / t),
            "omega": omega, "F": omega / system.frequency_scale(),
            "phi": phi * amplitude * float(system.p["length"]), "amplitude": amplitude,
            "amplitude_max": a_max, "amplitude_min": a_min}

