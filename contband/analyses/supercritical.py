r"""Free vibration where no linear mode starts a backbone: the band in air above V = 1.

Above the critical speed the FE band in air loses its linear fundamental (on the default
mesh to FE flutter at V = 1.06, docs/supercritical.md), so :func:`~contband.analyses.
backbone.backbone` cannot start there. At finite amplitude the stretching raises the
tension, :math:`T = T_0 + \tfrac{EA}{2L}\int w_x^2`, so the effective speed
:math:`V_T = v\sqrt{m/T}` is lower than V, and a periodic free vibration can exist where
the linear state has none. Two ways to reach such a solution:

* :func:`air_density_homotopy`: free vibration at fixed amplitude continued in the air
  density from the vacuum solution (which exists: the vacuum string is gyroscopically
  stable) to the band's density;
* :func:`~contband.analyses.sweep.parameter_continuation` in ``velocity`` at fixed amplitude
  from a subcritical speed;
* :func:`rotating_wave`: the first-principles construction. A travelling (complex) mode
  :math:`w = \mathrm{Re}(\varphi e^{i\omega t})` keeps :math:`\int w_x^2dx` nearly
  constant in time, so the tension is constant, :math:`T = T_0 + \tfrac{EA}{4L}
  \int|\varphi_x|^2dx`, and the motion is the *linear* mode of the string at tension
  T (speed :math:`V_T = V\sqrt{T_0/T}`) with the added mass of the air. Solving for the T
  whose mode has the requested amplitude gives the branch point by point; it is the
  HB start of :func:`supercritical_backbone` (``start="rotating_wave"``) and an
  independent check of its result (they agree to 0.2 % at A/L = 0.01, V = 1.4).

:func:`backbone_from_point` then continues any free-vibration point in amplitude, in both
directions, to find where its branch ends. :func:`supercritical_backbone` chains the first
and the last.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from contband._core import threads
from contband._core.checks import number, optional, show
from contband._core.errors import NoSolutionError, ParameterError
from contband._core.status import Status
from contband.analyses._common import (
    check_arguments,
    check_range,
    control_settings,
    harmonic_control,
    resolve_step,
)
from contband.analyses.backbone import _amplitude_event
from contband.analyses.limits import Limits
from contband.analyses.problems import Backbone
from contband.analyses.sweep import parameter_continuation
from contband.analyses.tracer import trace
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.discretizations.harmonic_balance import HarmonicBalance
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

    .. math:: T - T_0 = rac{EA}{4L}A^2\int_0^L|\hatarphi_x|^2dx,
              \qquad \hatarphi = arphi/arphi(L/2),

    the time average of the Kirchhoff tension, which is constant in time for a travelling
    wave. Returns ``tension``, ``velocity_T``, ``amplitude`` (A/L), ``F`` (model units),
    ``shapes`` (rows, :math:`\hatarphi` on the string DOFs) and ``end`` (why the branch
    stops before :math:`T_0`, "" if it reaches it: then it ends in the linear mode at
    A = 0).
    """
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
def rotating_wave(system: System, amplitude: float, mode: int = 1) -> dict:
    r"""Rotating-wave estimate at mid-span ``amplitude`` (A/L).

    One point of :func:`rotating_wave_branch`: the bracketing step of the branch is
    refined by Brent's method in T (each evaluation takes the eigenpair nearest to the
    bracket's, matched by its shape).

    Returns ``tension``, ``velocity_T``, ``F``, ``omega``, ``phi`` (string shape with
    :math:`arphi(L/2) = A`), ``amplitude``, and the branch's range ``amplitude_max``
    (T -> mv^2, F -> 0) and ``amplitude_min`` (where the linear mode at :math:`V_T` is lost
    on this mesh; 0 if the branch reaches the linear limit).

    Raises
    ------
    NoSolutionError
        If the branch does not reach ``amplitude`` (with its range).
    """
    check_arguments(system=system, mode=mode)
    amplitude = number("amplitude", amplitude, positive=True)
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


def air_density_homotopy(system: System, amplitude: float, *, harmonics=8,
                         eps2: float | None = None, h_range: tuple[int, int] = (4, 32),
                         mode: int = 1, step: StepOptions | None = None,
                         newton: NewtonOptions | None = None, max_points: int | None = 400,
                         progress=None) -> Branch:
    """Free vibration at fixed ``amplitude`` continued in ``air_density`` from 0 (vacuum).

    The start is the vacuum backbone of linear mode ``mode`` at the system's velocity
    (it exists above V = 1: the vacuum string is gyroscopically stable), traced to
    ``amplitude``; the end is the system's own air density.

    Raises
    ------
    NoSolutionError
        If the continuation does not reach the system's air density (with where it stopped).
    """
    if "air_density" not in system.p:
        raise ParameterError(f"model '{system.name}' has no air_density to continue in")
    rho = float(system.p["air_density"])
    if rho <= 0.0:
        raise ParameterError(f"air_density must be > 0 for the homotopy, got {rho}")
    vac = system.with_params(air_density=0.0)
    branch = parameter_continuation(vac, "air_density", (0.0, rho), amplitude=amplitude,
                                    harmonics=harmonics, eps2=eps2, h_range=h_range,
                                    mode=mode, step=step, newton=newton,
                                    max_points=max_points, progress=progress,
                                    branch_name="air_density_homotopy")
    last = branch.points[-1]
    if not branch.success or abs(last.lam - rho) > 1e-9 * rho:
        raise NoSolutionError(
            f"the air-density homotopy at velocity = {system.p['velocity']:g}, amplitude = "
            f"{amplitude:g} stopped at air_density = {last.lam:.4g} (of {rho:g}; F = "
            f"{last.data['F']:.4g}, {len(branch)} points): {branch.message}")
    return branch


def backbone_from_point(branch: Branch, amplitude: tuple[float, float], *, index: int = -1,
                        harmonics=None, eps2: float | None = None,
                        h_range: tuple[int, int] = (4, 32), step: StepOptions | None = None,
                        newton: NewtonOptions | None = None, max_points: int | None = None,
                        progress=None, name: str = "backbone", report_at=(),
                        tol: float | None = None, limits: Limits | None = None) -> Branch:
    """Continue the free-vibration point ``branch.points[index]`` in amplitude, both ways.

    ``branch`` is a fixed-amplitude parameter continuation (or a backbone); its system at
    that point (e.g. the air density reached by :func:`air_density_homotopy`) is kept.
    The branch is traced from the point down to ``amplitude[0]`` and up to
    ``amplitude[1]`` (or until it ends: a fold, F -> 0, a failed step) and joined, ordered
    by increasing arclength from the lower end. ``harmonics`` defaults to the point's
    count (fixed); ``"auto"`` adapts it to ``tol`` from the point's count on.
    """
    from contband.analyses.fold import _join

    a0, a1 = check_range("amplitude", amplitude, positive=True)
    holder = branch.context.get("holder")
    if holder is None:
        raise ParameterError("the branch has no continuation context (read from a file?)")
    point = branch.points[index]
    h_pt = int(point.data["harmonics"])
    prob = holder["by_size"].get(point.u.size) or holder["problem"]
    hb = prob.hb_at(point.lam).resize(h_pt)
    a_pt = float(getattr(prob, "amplitude", math.exp(point.lam)))
    control = harmonic_control(h_pt if harmonics is None else harmonics, eps2, h_range, tol)
    if control.adaptive:  # adapted from the point's own count on
        control = dataclasses.replace(control, h_start=min(max(h_pt, control.h_min),
                                                           control.h_max))
    if control.h_start != h_pt:
        hb = hb.resize(control.h_start)
    problem = Backbone(hb, prob.ref_dof, float(point.data["frequency"]))
    u0 = prob.resize_unknowns(point.u, control.h_start)
    system = hb.system
    scale = system.amplitude_scale()
    step = resolve_step(step or StepOptions(ds=0.05, ds_min=1e-7, ds_max=0.2, max_points=300),
                        max_points, "backbone")
    events = [_amplitude_event(system.n_dof, prob.ref_dof, scale, a1, "EP"),
              _amplitude_event(system.n_dof, prob.ref_dof, scale, a0, "EP",
                               end_status=Status.REACHED_END)]
    events += [_amplitude_event(system.n_dof, prob.ref_dof, scale, float(a), "UZ",
                                terminal=False) for a in report_at]
    parts = []
    for direction in (-1.0, 1.0):
        parts.append(trace(problem, u0.copy(), math.log(a_pt), control=control, step=step,
                           newton=newton, events=events, direction=direction,
                           progress=progress, name=name, limits=limits))
    out = _join(parts[0], parts[1])
    out.settings.update(analysis="backbone", started_from=branch.name,
                        start=dict(amplitude=a_pt, frequency=float(point.data["frequency"]),
                                   **{k: float(v) for k, v in system.p.items()
                                      if k in ("velocity", "air_density")}),
                        ends=[p.status.name for p in parts], amplitude_range=(a0, a1),
                        **control_settings(control))
    return out


#: Harmonics of the Newton solve from the rotating-wave estimate (before padding to H).
SEED_HARMONICS = 8


def _backbone_problem(system: System, phi: np.ndarray, omega: float, n_harmonics: int):
    """Backbone problem and unknowns ``[psi, omega, xi]`` from a complex shape (psi_r = 1)."""
    ref = system.amplitude_dof()
    free = system.with_params(force=0.0) if "force" in system.p else system
    hb = HarmonicBalance(free, n_harmonics)
    phi = np.asarray(phi, dtype=complex) / phi[ref]
    psi = np.zeros((2 * n_harmonics + 1, system.n_dof))
    psi[1], psi[2] = phi.real, -phi.imag
    psi[2, ref] = 0.0
    return Backbone(hb, ref, omega), np.concatenate([psi.ravel(), [omega, 0.0]])


def supercritical_backbone(system: System, amplitude: tuple[float, float], *,
                           start: str = "rotating_wave", start_amplitude: float | None = None,
                           harmonics="auto", eps2: float | None = None,
                           h_range: tuple[int, int] = (4, 32), mode: int = 1,
                           max_points: int | None = None, progress=None,
                           report_at=(), tol: float | None = None,
                           limits: Limits | None = None) -> tuple[Branch, dict]:
    """Backbone of a moving string (in air or vacuum) at a speed above the critical one.

    The branch is started at ``start_amplitude`` (default: the middle of ``amplitude``
    within the branch's range) from

    * ``start="rotating_wave"`` (default): the :func:`rotating_wave` estimate there, made
      an HB solution by Newton at fixed amplitude;
    * ``start="air_density"``: :func:`air_density_homotopy` from the vacuum solution;

    and traced in amplitude both ways over ``amplitude`` (:func:`backbone_from_point`) until
    it ends. ``harmonics="auto"`` (default) starts with :data:`SEED_HARMONICS` and adapts
    the count to ``tol`` along the branch; an integer fixes it. Returns ``(backbone,
    info)``, ``info`` with the start (rotating-wave estimate or homotopy branch).
    """
    from contband.analyses.tracer import HarmonicControl
    from contband.continuation.branch import Point

    check_arguments(system=system, harmonics=harmonics, eps2=eps2, h_range=h_range, mode=mode,
                    max_points=max_points, progress=progress, report_at=report_at)
    start_amplitude = optional(number, "start_amplitude", start_amplitude, positive=True)
    a0, a1 = check_range("amplitude", amplitude, positive=True)
    if not isinstance(start, str) or start not in ("rotating_wave", "air_density"):
        raise ParameterError(f"start must be 'rotating_wave' or 'air_density', got "
                             f"{show(start)}")
    auto = isinstance(harmonics, str) and harmonics == "auto"
    if not auto and (isinstance(harmonics, (str, bool)) or int(harmonics) != harmonics
                     or harmonics < 1):
        raise ParameterError(f"harmonics must be 'auto' or an integer >= 1, got {harmonics!r}")
    h = SEED_HARMONICS if auto else int(harmonics)
    info: dict = {"start": start}
    if start == "air_density":
        a_s = a1 if start_amplitude is None else float(start_amplitude)
        seed = air_density_homotopy(system, a_s, harmonics=harmonics if auto else h,
                                    eps2=eps2, h_range=h_range, mode=mode, progress=progress)
        info["homotopy"] = seed
    else:
        branch = rotating_wave_branch(system, mode)
        lo = float(branch["amplitude"][-1]) if branch["end"] else 0.0
        hi = float(branch["amplitude"][0])
        a_s = (float(start_amplitude) if start_amplitude is not None else
               0.5 * (max(a0, lo) + min(a1, hi)))
        est = rotating_wave(system, a_s, mode)
        info["rotating_wave"] = {k: v for k, v in est.items() if k != "phi"}
        # Newton from the one-harmonic estimate with a moderate count first; the requested
        # count is then reached by zero padding (exact) and re-convergence in the tracer
        h_seed = min(h, SEED_HARMONICS)
        problem, u0 = _backbone_problem(system, est["phi"], est["omega"], h_seed)
        lam0 = math.log(a_s * system.amplitude_scale())
        control = HarmonicControl.fixed(h_seed)
        seed = trace(problem, u0, lam0, control=control,
                     step=StepOptions(max_points=1), name="rotating_wave_start",
                     events=[])
        if not seed.points:
            raise NoSolutionError(
                f"Newton did not converge from the rotating-wave estimate at A/L = {a_s:g} "
                f"(F = {est['F']:.4g}, velocity = {system.p['velocity']:g})")
        pt = seed.points[0]
        seed.points = [Point(pt.u, pt.lam, pt.tangent, label="", data=pt.data)]
    bb = backbone_from_point(seed, (a0, a1), harmonics="auto" if auto else h, eps2=eps2,
                             h_range=h_range, max_points=max_points, progress=progress,
                             name="supercritical_backbone", report_at=report_at, tol=tol,
                             limits=limits)
    bb.settings["supercritical_start"] = start
    return bb, info

