"""A backbone started at a finite amplitude, where no linear mode starts one.

Above the critical speed the FE band in air loses its linear fundamental
(docs/supercritical.md). The branch is started at one amplitude from

* the rotating-wave estimate made an HB solution by Newton
  (:func:`~contband.analyses.starts.rotating_wave_seed`), or
* the air-density homotopy from the vacuum solution
  (:func:`~contband.analyses.homotopy.air_density_homotopy`),

and continued in amplitude both ways (:func:`~contband.analyses.branches.
backbone_from_point`). :func:`finite_amplitude_backbone` is the body of
:func:`~contband.analyses.supercritical.supercritical_backbone` and of
``backbone(start="rotating_wave" | "air_density")``.
"""

from __future__ import annotations

from contband.analyses.branches import backbone_from_point
from contband.analyses.homotopy import air_density_homotopy
from contband.analyses.limits import Limits
from contband.analyses.starts import SEED_HARMONICS, rotating_wave_seed
from contband.continuation.branch import Branch
from contband.systems._base import System
from contband.systems.string.rotating_wave import rotating_wave_branch, rotating_wave_estimate


def finite_amplitude_backbone(system: System, amplitude: tuple[float, float], *,
                              start: str, start_amplitude: float | None, harmonics,
                              eps2: float | None, h_range: tuple[int, int], mode: int,
                              max_points: int | None, progress, report_at,
                              tol: float | None, limits: Limits | None
                              ) -> tuple[Branch, dict]:
    """``(backbone, info)`` from a start at ``start_amplitude``.

    ``start_amplitude`` defaults to the middle of ``amplitude`` within the branch's range.
    Arguments checked by the caller (``harmonics`` is ``"auto"`` or an integer).
    """
    a0, a1 = amplitude
    auto = isinstance(harmonics, str) and harmonics == "auto"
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
        est = rotating_wave_estimate(system, a_s, mode)
        info["rotating_wave"] = {k: v for k, v in est.items() if k != "phi"}
        seed = rotating_wave_seed(system, a_s, est, h)
    bb = backbone_from_point(seed, (a0, a1), harmonics="auto" if auto else h, eps2=eps2,
                             h_range=h_range, max_points=max_points, progress=progress,
                             name="supercritical_backbone", report_at=report_at, tol=tol,
                             limits=limits)
    bb.settings["supercritical_start"] = start
    return bb, info
