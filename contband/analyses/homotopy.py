"""Starts reached by a homotopy: a parameter continued from where the solution is easy.

* :func:`force_homotopy`: a strongly nonlinear forced response at one frequency, reached
  by continuing the force amplitude from a nearly linear response (``1e-3`` of it);
* :func:`air_density_homotopy`: free vibration at fixed amplitude continued in the air
  density from the vacuum solution (which exists above V = 1: the vacuum string is
  gyroscopically stable) to the band's density.

Both compose :func:`~contband.analyses.parameter.trace_in_parameter`, the body of
:func:`~contband.analyses.sweep.parameter_continuation`, with that function's defaults.
"""

from __future__ import annotations

import logging

from contband._core.errors import NoSolutionError, ParameterError
from contband.analyses._common import check_arguments, controlled
from contband.analyses.parameter import trace_in_parameter
from contband.continuation.branch import Branch
from contband.continuation.options import NewtonOptions, StepOptions
from contband.systems._base import System

log = logging.getLogger("contband")


def _in_parameter(system: System, name: str, values, *, harmonics, eps2=None,
                  h_range=(4, 32), mode: int = 1, newton=None, **kw) -> Branch:
    """``parameter_continuation(system, name, values, ...)`` with its defaults (no tol)."""
    control, max_seconds = controlled(harmonics, eps2, h_range, None)
    h_range = (control.h_min, control.h_max)
    backbone_kw = dict(harmonics=harmonics, tol=None, eps2=eps2, h_range=h_range, mode=mode,
                       newton=newton)
    p0, p1 = (system.parameter(name).validate(float(v)) for v in values)
    return trace_in_parameter(system, name, p0, p1, control=control, backbone_kw=backbone_kw,
                              newton=newton, max_seconds=max_seconds, **kw)


def force_homotopy(system: System, omega: float, n_harmonics: int) -> Branch:
    """The forced response at ``omega`` continued in the force from ``1e-3`` of it."""
    force = system.p["force"]
    log.info("start did not converge at omega = %.6g; continuing the force from %.3g",
             omega, 1e-3 * force)
    return _in_parameter(system.with_params(force=1e-3 * force), "force",
                         (1e-3 * force, force), frequency=omega, harmonics=n_harmonics)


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
    check_arguments(system=system, harmonics=harmonics, eps2=eps2, h_range=h_range,
                    mode=mode, step=step, newton=newton, max_points=max_points,
                    progress=progress)
    if "air_density" not in system.p:
        raise ParameterError(f"model '{system.name}' has no air_density to continue in")
    rho = float(system.p["air_density"])
    if rho <= 0.0:
        raise ParameterError(f"air_density must be > 0 for the homotopy, got {rho}")
    vac = system.with_params(air_density=0.0)
    branch = _in_parameter(vac, "air_density", (0.0, rho), amplitude=float(amplitude),
                           harmonics=harmonics, eps2=eps2, h_range=h_range, mode=mode,
                           step=step, newton=newton, max_points=max_points,
                           progress=progress, branch_name="air_density_homotopy")
    last = branch.points[-1]
    if not branch.success or abs(last.lam - rho) > 1e-9 * rho:
        raise NoSolutionError(
            f"the air-density homotopy at velocity = {system.p['velocity']:g}, amplitude = "
            f"{amplitude:g} stopped at air_density = {last.lam:.4g} (of {rho:g}; F = "
            f"{last.data['F']:.4g}, {len(branch)} points): {branch.message}")
    return branch
