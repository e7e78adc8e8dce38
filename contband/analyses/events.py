"""What is watched along a branch: amplitude, frequency and parameter-bound events.

Each function returns :class:`~contband.continuation.events.Event` objects on the unknowns
of one problem of :mod:`contband.analyses.problems`; the public analyses choose theirs
and hand them to :func:`~contband.analyses.tracer.trace`. Terminal events end a branch
(``"EP"``, with the status given), the others label a point located exactly (``"UZ"`` at a
value of the continuation variable, ``"UA"`` at an amplitude).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from contband._core.status import Status
from contband.analyses.amplitude import peak, peak_location
from contband.continuation._base import Event, parameter_bound_event
from contband.continuation.branch import Point


def amplitude_event(n_dof: int, ref: int, scale: float, target: float, label: str,
                    terminal: bool = True, end_status: Status = Status.REACHED_END) -> Event:
    """:math:`A/A_{scale} - A_{target}` on backbone unknowns ``[psi, omega, xi]``, ``lam = ln a``.

    :math:`A = \\max_t |q_r(t)|` at DOF ``ref`` is kept in ``point.data["_peak"]``, shared
    by the events and the record of the point.
    """
    def f(p: Point) -> float:
        if "_peak" not in p.data:
            p.data["_peak"] = peak_location(np.exp(p.lam) * p.u[:-2].reshape(-1, n_dof)[:, ref])
        return p.data["_peak"][0] / scale - target
    return Event(label, f, terminal=terminal, end_status=end_status)


def frequency_event(scale: float, target: float, label: str = "UZ") -> Event:
    """Non-terminal event :math:`|\\omega|/\\omega_{scale} - F` on ``[psi, omega, xi]`` unknowns."""
    return Event(label, lambda p: abs(float(p.u[-2])) / scale - target)


def amplitude_range_events(n_dof: int, ref: int, scale: float, a_start: float, a_end: float,
                           report_at=()) -> list[Event]:
    """The ends of a backbone, and its points at the amplitudes ``report_at`` (``"UZ"``).

    A backbone from ``a_start`` (model units) ends at ``a_end`` (scaled) or back below a
    tenth of its start (``LEFT_DOMAIN``).
    """
    events = [amplitude_event(n_dof, ref, scale, a_end, "EP"),
              amplitude_event(n_dof, ref, scale, 0.1 * a_start / scale, "EP",
                              end_status=Status.LEFT_DOMAIN)]
    return events + [amplitude_event(n_dof, ref, scale, float(a), "UZ", terminal=False)
                     for a in report_at]


def frequency_range_events(w0: float, w1: float, report_at=()) -> list[Event]:
    """The ends of a frequency sweep, and its points at the frequencies ``report_at``.

    A sweep from ``w0`` ends at ``w1`` or half the range behind ``w0`` (``LEFT_DOMAIN``).
    """
    sign = 1.0 if w1 > w0 else -1.0
    events = [parameter_bound_event(w1),
              parameter_bound_event(w0 - sign * 0.5 * abs(w1 - w0),
                                    end_status=Status.LEFT_DOMAIN)]
    return events + [Event("UZ", lambda p, w=float(w): float(p.lam - w)) for w in report_at]


def response_amplitude_events(n_dof: int, ref: int, scale: float, amplitudes) -> list[Event]:
    """``"UA"`` where the reported amplitude of a forced response crosses ``amplitudes``.

    The unknowns ``u`` are the coefficients, at any harmonic count.
    """
    def amplitude(p, a):
        return peak(p.u.reshape(-1, n_dof)[:, ref]) / scale - a

    return [Event("UA", lambda p, a=float(a): amplitude(p, a)) for a in amplitudes]


def parameter_range_events(par, p0: float, p1: float, report_at=()):
    """``(events, behind)`` of a continuation in a parameter from ``p0`` to ``p1``.

    The branch ends at ``p1`` (on the bound of the parameter's allowed range by landing
    there exactly, which the domain does) or half the range behind ``p0`` (``behind``,
    ``LEFT_DOMAIN``); ``"UZ"`` at the values ``report_at``.
    """
    behind = parameter_bound_event(p0 - math.copysign(0.5 * abs(p1 - p0), p1 - p0),
                                   end_status=Status.LEFT_DOMAIN)
    events = [behind] if p1 in (par.lower, par.upper) else [parameter_bound_event(p1), behind]
    events += [dataclasses.replace(parameter_bound_event(v, "UZ"), terminal=False)
               for v in report_at]
    return events, behind


def amplitude_window_events(n_dof: int, ref: int, scale: float,
                            amplitude_max: float) -> list[Event]:
    """The ends of a free vibration at fixed frequency (unknowns ``[psi, a, xi]``).

    It ends at the top of the amplitude window, ``amplitude_max`` (scaled), or back at the
    linear limit ``a = 0``.
    """
    def reported(p: Point) -> float:
        psi = p.u[:-2].reshape(-1, n_dof)[:, ref]
        return peak(p.u[-2] * psi) / scale

    return [Event("EP", lambda p: reported(p) - amplitude_max, terminal=True),
            Event("EP", lambda p: float(p.u[-2]), terminal=True)]


def cusp_event(omega_weight: float, tol: float = 1e-4) -> Event:
    """Turning point of the fold curve in the parameter: cusp (CP) or limit point (LP).

    The parameter component :math:`\\dot p` of the tangent changes sign. On the fold
    curve :math:`w^T R_\\omega \\dot\\omega + w^T R_p \\dot p = 0`, so where
    :math:`w^T R_\\omega \\ne 0` the frequency component vanishes too, the tangent is the
    null vector :math:`(v, 0, 0)` and the quadratic fold coefficient :math:`g_x v` is
    zero: a cusp, labelled ``"CP"``. Where instead :math:`\\dot\\omega \\ne 0`
    (weighted component ``omega_weight * |t_omega| >= tol`` of the unit tangent), it is
    :math:`w^T R_\\omega = 0`: the fold is a singular point (branch point or isola
    centre) of the frequency response at that parameter value; it is labelled ``"LP"``,
    a limit point of the fold curve.
    """

    def classify(p: Point) -> str:
        return "CP" if omega_weight * abs(p.tangent[-2]) < tol else "LP"

    return Event("CP", lambda p: float(p.tangent[-1]), classify=classify)


def fold_curve_events(lo: float, hi: float, frequency, report_at=()) -> list[Event]:
    """The ends of a fold curve in a parameter, and its points at ``report_at`` (``"UZ"``).

    It ends where the parameter leaves ``[lo, hi]``, where the fold frequency leaves
    ``frequency`` (a checked ``(omega_min, omega_max)``) or, without it, where it reaches 0.
    """
    events = [parameter_bound_event(lo), parameter_bound_event(hi)]
    if frequency is None:
        events.append(Event("EP", lambda p: float(p.u[-1]), terminal=True,
                            end_status=Status.LEFT_DOMAIN))
    else:
        for w in frequency:
            events.append(Event("EP", lambda p, w=w: float(p.u[-1] - w), terminal=True))
    return events + [Event("UZ", lambda p, v=float(v): float(p.lam - v)) for v in report_at]
