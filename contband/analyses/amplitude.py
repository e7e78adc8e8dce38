"""The reported amplitude :math:`A = \\max_\\tau |q(\\tau)|` of Fourier series, exactly.

Every amplitude contband reports (``point.data["amplitude"]``, the mid-span
:math:`\\max_t|w(L/2, t)|` of the strings, and ``amplitude_span``, the maximum over the
span) is the maximum over one period of the modulus of a real Fourier series
(rows :math:`a_0, a_1, b_1, \\ldots`). This module computes it to rounding, together
with the maximiser :math:`\\tau^*` and the sign of :math:`q(\\tau^*)`, so that a
continuation can *hold* it: by the envelope theorem (:math:`q'(\\tau^*) = 0`)

.. math::

    \\frac{\\partial A}{\\partial X} = \\operatorname{sign}(q(\\tau^*))
    \\,[1, \\cos\\tau^*, \\sin\\tau^*, \\cos 2\\tau^*, \\ldots],

which is exact wherever the maximiser is unique. Where two maxima of :math:`|q|` are
equal (e.g. the positive and negative extremes of an oscillator whose asymmetry changes
sign) :math:`A` is continuous with a kink, and this is one of its one-sided derivatives.
"""

from __future__ import annotations

import numpy as np

from contband.discretizations.harmonic_balance import synthesize

#: Samples per harmonic row of the grid search (16 (2H + 1) samples in one period).
GRID = 16
#: Local maxima of the sampled :math:`|q|` within this fraction of the sampled maximum are
#: all refined: the grid underestimates a maximum by at most about
#: :math:`(\\pi h/(16(2h+1)))^2/2 \\approx 5\\cdot10^{-3}` relative for smooth series, so
#: the true global maximum is always among the candidates.
CANDIDATES = 0.25


def _derivatives(X: np.ndarray, tau: np.ndarray):
    """:math:`q_c, q_c', q_c''` at ``tau[c]`` for column ``c`` of ``X`` (one phase per column)."""
    h = (X.shape[0] - 1) // 2
    k = np.arange(1, h + 1, dtype=float)
    ph = tau[:, None] * k
    cos, sin = np.cos(ph), np.sin(ph)
    a, b = X[1::2].T, X[2::2].T  # (m, h)
    ca, sb = cos * a, sin * b
    q = X[0] + np.sum(ca + sb, axis=1)
    d1 = np.sum((cos * b - sin * a) * k, axis=1)
    d2 = -np.sum((ca + sb) * (k * k), axis=1)
    return q, d1, d2


def peak_location(X: np.ndarray):
    """:math:`\\max_\\tau|q(\\tau)|`, maximiser and sign of :math:`q` there.

    Parameters
    ----------
    X
        Fourier coefficients, shape ``(2H + 1,)`` for one series or ``(2H + 1, m)`` for
        ``m`` series (columns), rows :math:`a_0, a_1, b_1, \\ldots`.

    Returns
    -------
    value, tau, sign
        Arrays of shape ``(m,)`` (scalars for a 1-D ``X``).

    Notes
    -----
    A grid search (``GRID (2H + 1)`` samples) finds every local maximum of :math:`|q|`
    within ``CANDIDATES`` of the sampled maximum; each is refined by Newton iterations on
    :math:`q'(\\tau) = 0` and the largest refined value wins. Refining all candidates,
    not only the sampled maximum, keeps the result exact when two maxima are nearly equal
    and the maximiser jumps from one to the other.
    """
    X = np.asarray(X, dtype=float)
    single = X.ndim == 1
    X2 = X.reshape(X.shape[0], -1)
    m = X2.shape[1]
    h = (X2.shape[0] - 1) // 2
    if h == 0:
        v = np.abs(X2[0])
        out = v, np.zeros(m), np.where(X2[0] < 0, -1.0, 1.0)
        return tuple(float(a[0]) for a in out) if single else out
    n = GRID * (2 * h + 1)
    tau = 2.0 * np.pi * np.arange(n) / n
    qs = synthesize(X2, tau)  # (n, m)
    a = np.abs(qs)
    best = a.max(axis=0)
    local = (a >= np.roll(a, 1, axis=0)) & (a >= np.roll(a, -1, axis=0))
    local &= a >= (1.0 - CANDIDATES) * best
    ti, ci = np.nonzero(local)
    t = tau[ti]
    Xc = X2[:, ci]
    # start from the vertex of the parabola through the three samples around each maximum
    dt = 2.0 * np.pi / n
    am, ap = a[(ti - 1) % n, ci], a[(ti + 1) % n, ci]
    curv = am - 2.0 * a[ti, ci] + ap
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(curv < 0.0, 0.5 * (am - ap) / curv, 0.0)
    t = t + np.clip(shift, -1.0, 1.0) * dt
    for _ in range(20):
        q, d1, d2 = _derivatives(Xc, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(d2 != 0.0, d1 / d2, 0.0)
        step = np.clip(step, -dt, dt)  # stay in the grid cell's neighbourhood
        if np.all(np.abs(step) <= 1e-15 * (1.0 + np.abs(t))):
            break  # q(t) is stationary to rounding: keep this t and q
        t = t - step
    else:
        q = _derivatives(Xc, t)[0]
    v = np.abs(q)
    # a refinement that did not improve on its grid sample (a degenerate flat maximum)
    # keeps the sample
    worse = v < a[ti, ci]
    t = np.where(worse, tau[ti], t)
    q = np.where(worse, qs[ti, ci], q)
    v = np.abs(q)
    # per column, the candidate with the largest refined value
    order = np.lexsort((-v, ci))
    first = np.ones(order.size, dtype=bool)
    first[1:] = ci[order][1:] != ci[order][:-1]
    pick = order[first]
    value = v[pick]
    tau_star = t[pick]
    sign = np.where(q[pick] < 0, -1.0, 1.0)
    if single:
        return float(value[0]), float(tau_star[0]), float(sign[0])
    return value, tau_star, sign


def peak(X: np.ndarray) -> float:
    """:math:`\\max_\\tau |q(\\tau)|` of one Fourier series (rows :math:`a_0, a_1, b_1, ...`)."""
    return peak_location(np.asarray(X).reshape(-1))[0]


def peak_gradient(X: np.ndarray) -> tuple[float, np.ndarray]:
    """Amplitude :math:`A = \\max_\\tau|q|` of one series and its gradient in ``X``."""
    X = np.asarray(X, dtype=float).reshape(-1)
    value, tau, sign = peak_location(X)
    h = (X.size - 1) // 2
    k = np.arange(1, h + 1)
    grad = np.empty(X.size)
    grad[0] = 1.0
    grad[1::2] = np.cos(k * tau)
    grad[2::2] = np.sin(k * tau)
    return value, sign * grad


def span_peak(X: np.ndarray, dofs) -> float:
    """:math:`\\max` over the columns ``dofs`` of ``X`` of :math:`\\max_\\tau |q|`.

    For the strings' piecewise linear transverse field the maximum over the span is
    attained at a node, so over the transverse DOFs this is
    :math:`\\max_{x,t}|w(x, t)|` exactly.
    """
    return float(np.max(peak_location(np.asarray(X)[:, dofs])[0]))
