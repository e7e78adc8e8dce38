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

from contband._core import threads
from contband._core.checks import number, optional, show
from contband._core.errors import ParameterError
from contband.analyses._common import (
    DEFAULT_H_RANGE,
    MAX_HARMONICS,
    check_arguments,
    check_range,
    refuse_unused_harmonic_options,
)
from contband.analyses.branches import backbone_from_point as backbone_from_point
from contband.analyses.finite_amplitude import finite_amplitude_backbone
from contband.analyses.homotopy import air_density_homotopy as air_density_homotopy
from contband.analyses.limits import Limits
from contband.analyses.starts import SEED_HARMONICS as SEED_HARMONICS
from contband.continuation.branch import Branch
from contband.systems._base import System
from contband.systems.string.rotating_wave import rotating_wave_branch as rotating_wave_branch
from contband.systems.string.rotating_wave import rotating_wave_estimate


@threads.managed
def rotating_wave(system: System, amplitude: float, mode: int = 1) -> dict:
    r"""Rotating-wave estimate at mid-span ``amplitude`` (A/L).

    One point of :func:`rotating_wave_branch`: the bracketing step of the branch is
    refined by Brent's method in T (each evaluation takes the eigenpair nearest to the
    bracket's, matched by its shape).

    Returns ``tension``, ``velocity_T``, ``F``, ``omega``, ``phi`` (string shape with
    :math:`\varphi(L/2) = A`), ``amplitude``, and the branch's range ``amplitude_max``
    (T -> mv^2, F -> 0) and ``amplitude_min`` (where the linear mode at :math:`V_T` is lost
    on this mesh; 0 if the branch reaches the linear limit).

    Raises
    ------
    NoSolutionError
        If the branch does not reach ``amplitude`` (with its range).
    """
    check_arguments(system=system, mode=mode)
    amplitude = number("amplitude", amplitude, positive=True)
    return rotating_wave_estimate(system, amplitude, mode)


def supercritical_backbone(system: System, amplitude: tuple[float, float], *,
                           start: str = "rotating_wave", start_amplitude: float | None = None,
                           harmonics="auto", eps2: float | None = None,
                           h_range: tuple[int, int] | None = None, mode: int = 1,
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
    harmonics = check_arguments(system=system, harmonics=harmonics, eps2=eps2,
                                h_range=h_range, mode=mode, max_points=max_points,
                                progress=progress, report_at=report_at)["harmonics"]
    refuse_unused_harmonic_options(harmonics, h_range)
    start_amplitude = optional(number, "start_amplitude", start_amplitude, positive=True)
    a0, a1 = check_range("amplitude", amplitude, positive=True)
    if not isinstance(start, str) or start not in ("rotating_wave", "air_density"):
        raise ParameterError(f"start must be 'rotating_wave' or 'air_density', got "
                             f"{show(start)}")
    if not isinstance(harmonics, (str, int)):  # a HarmonicControl: the start sets the count
        raise ParameterError(f"harmonics must be 'auto' or an integer >= 1 and <= "
                             f"{MAX_HARMONICS}, got {show(harmonics, 40)}")
    return finite_amplitude_backbone(system, (a0, a1), start=start,
                                     start_amplitude=start_amplitude, harmonics=harmonics,
                                     eps2=eps2, h_range=h_range or DEFAULT_H_RANGE,
                                     mode=mode,
                                     max_points=max_points, progress=progress,
                                     report_at=report_at, tol=tol, limits=limits)
