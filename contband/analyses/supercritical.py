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
  from a subcritical speed.

:func:`backbone_from_point` then continues any free-vibration point in amplitude, in both
directions, to find where its branch ends. :func:`supercritical_backbone` chains the first
and the last.
"""

from __future__ import annotations

import math

import numpy as np

from contband._core.errors import NoSolutionError, ParameterError
from contband._core.status import Status
from contband.analyses._common import check_range, harmonic_control, resolve_step
from contband.analyses.backbone import _amplitude_event, _control_settings
from contband.analyses.problems import Backbone
from contband.analyses.sweep import parameter_continuation
from contband.analyses.tracer import trace
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.systems._base import System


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
                        progress=None, name: str = "backbone", report_at=()) -> Branch:
    """Continue the free-vibration point ``branch.points[index]`` in amplitude, both ways.

    ``branch`` is a fixed-amplitude parameter continuation (or a backbone); its system at
    that point (e.g. the air density reached by :func:`air_density_homotopy`) is kept.
    The branch is traced from the point down to ``amplitude[0]`` and up to
    ``amplitude[1]`` (or until it ends: a fold, F -> 0, a failed step) and joined, ordered
    by increasing arclength from the lower end. ``harmonics`` defaults to the point's.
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
    control = harmonic_control(h_pt if harmonics is None else harmonics, eps2, h_range)
    if control.h_start != h_pt:
        hb = hb.resize(control.h_start)
    problem = Backbone(hb, prob.ref_dof, float(point.data["frequency"]))
    u0 = prob.resize_unknowns(point.u, control.h_start)
    system = hb.system
    scale = system.amplitude_scale()
    step = resolve_step(step, max_points,
                        StepOptions(ds=0.05, ds_min=1e-7, ds_max=0.2, max_points=300))
    events = [_amplitude_event(system.n_dof, prob.ref_dof, scale, a1, "EP"),
              _amplitude_event(system.n_dof, prob.ref_dof, scale, a0, "EP",
                               end_status=Status.REACHED_END)]
    events += [_amplitude_event(system.n_dof, prob.ref_dof, scale, float(a), "UZ",
                                terminal=False) for a in report_at]
    parts = []
    for direction in (-1.0, 1.0):
        parts.append(trace(problem, u0.copy(), math.log(a_pt), control=control, step=step,
                           newton=newton, events=events, direction=direction,
                           progress=progress, name=name))
    out = _join(parts[0], parts[1])
    out.settings.update(analysis="backbone", started_from=branch.name,
                        start=dict(amplitude=a_pt, frequency=float(point.data["frequency"]),
                                   **{k: float(v) for k, v in system.p.items()
                                      if k in ("velocity", "air_density")}),
                        ends=[p.status.name for p in parts], amplitude_range=(a0, a1),
                        **_control_settings(control))
    return out


def supercritical_backbone(system: System, amplitude: tuple[float, float], *,
                           start_amplitude: float | None = None, harmonics=8,
                           eps2: float | None = None, h_range: tuple[int, int] = (4, 32),
                           mode: int = 1, max_points: int | None = None,
                           progress=None) -> tuple[Branch, Branch]:
    """Backbone of the band in air at a speed where its linear mode does not exist.

    :func:`air_density_homotopy` at ``start_amplitude`` (default ``amplitude[1]``), then
    :func:`backbone_from_point` over ``amplitude``. Returns ``(backbone, homotopy)``.
    """
    a0, a1 = check_range("amplitude", amplitude, positive=True)
    a_s = a1 if start_amplitude is None else float(start_amplitude)
    if a_s <= 0.0:
        raise ParameterError(f"start_amplitude must be > 0, got {a_s}")
    hom = air_density_homotopy(system, a_s, harmonics=harmonics, eps2=eps2, h_range=h_range,
                               mode=mode, progress=progress)
    bb = backbone_from_point(hom, (max(a0, 1e-6 * a1), a1), harmonics=None, eps2=eps2,
                             h_range=h_range, max_points=max_points, progress=progress,
                             name="supercritical_backbone")
    bb.settings["homotopy"] = {"points": len(hom), "start_amplitude": a_s,
                               "labels": [p.label for p in hom.points if p.label]}
    return bb, hom


def branch_summary(branch: Branch) -> dict:
    """Amplitude range, frequency range and special points of a branch (for reports)."""
    amp = np.array([p.data.get("amplitude", np.nan) for p in branch.points])
    f = np.array([p.data.get("F", np.nan) for p in branch.points])
    return {"n_points": len(branch), "status": branch.status.name,
            "amplitude": (float(np.nanmin(amp)), float(np.nanmax(amp))),
            "F": (float(np.nanmin(f)), float(np.nanmax(f))),
            "special": [(p.label, float(p.data.get("amplitude", np.nan)),
                         float(p.data.get("F", np.nan))) for p in branch.points if p.label]}
