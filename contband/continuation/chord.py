"""The rules of a chord (Shamanskii) corrector.

When a reused factorization's correction is applied, when the corrector has converged,
when to factorize again, and how many iterations full Newton would have taken (for the
step control).

Functions of the correction sizes only; :class:`~contband.continuation.corrector.Corrector`
applies them.
"""

from __future__ import annotations

import math

#: A chord correction that contracts the previous one by more than this is not applied
#: (a Newton step from the same iterate instead); between ``max_contraction`` and it the
#: correction is applied and the next one computed anew.
REJECT = 0.5

#: A chord corrector converges to this fraction of the Newton tolerance before its closing
#: Newton step (measured: the folds' Floquet multiplier then sits at 1 to 1e-13, as with
#: full Newton, against 1.5e-10 when closing at the tolerance).
POLISH = 1e-2


def _newton_count(sizes: list[float], reused: list[bool], pair: str, tol: float,
                  it: int) -> int:
    """Iterations full Newton takes from the same predictor (for the step control).

    The first correction from the predictor's factorization is Newton's; the next one,
    from the same factorization at the first iterate, equals Newton's second to leading
    order (the factorization is one correction away): ``pair = "chord"``. So
    :math:`\\kappa_1 = d_2/d_1^2` estimates Newton's quadratic constant, the third
    correction gives a second estimate from the contraction,
    :math:`\\kappa_2 = (d_3/d_2)/(2d_1)` (the factorization is about :math:`d_1` from the
    solution), and Newton's corrections are modelled as :math:`d_{j+1} = \\kappa d_j^2`,
    :math:`\\kappa = \\sqrt{\\kappa_1\\kappa_2}`, until one is below ``tol``. Where the
    model cannot tell whether Newton's third correction is below ``tol`` (which decides
    whether the step grows, :func:`_borderline`), the corrector took Newton's second step
    (``pair = "newton"``): the counts up to 3 are measured, beyond them modelled from the
    second and third corrections. Without a pair: ``it``. ``reused`` tells which
    corrections came from a reused factorization.
    """
    if not pair or len(sizes) < 2:
        return min(it, len(sizes))
    if pair == "newton":
        for k in (2, 3):
            if len(sizes) >= k and sizes[k - 1] <= tol:
                return k
        if len(sizes) < 3:
            return it
        d, kappa, k = sizes[2], sizes[2] / sizes[1] ** 2, 3
    else:
        d, kappa, k = sizes[0], sizes[1] / sizes[0] ** 2, 1
        if len(sizes) > 2 and reused[2] and sizes[1] > 0 and sizes[2] < sizes[1]:
            kappa = math.sqrt(kappa * sizes[2] / sizes[1] / (2.0 * sizes[0]))
    while d > tol and k < 50:
        d = kappa * d * d
        k += 1
    return k


#: Half-width (a factor) of the window around ``tol`` in which the modelled third Newton
#: correction is not trusted (:func:`_borderline`). Measured over 319 steps of four branches
#: (studies/benchmarks/bench_newton.py model): with 30 the step control decides as with full
#: Newton in all of them (8: 6 differ) at Newton's second step taken in a third of them.
BORDERLINE = 30.0


def _borderline(d1: float, d2: float, tol: float) -> bool:
    """Whether Newton's third correction is too close to ``tol`` for the model.

    Modelled as :math:`d_2^3/d_1^2`, it is within a factor :data:`BORDERLINE` of ``tol``
    (the model's spread, :func:`_newton_count`).
    """
    d3 = d2**3 / d1**2 if d1 > 0 else 0.0
    return tol / BORDERLINE <= d3 <= BORDERLINE * tol


def _converged(fresh: bool, sizes: list[float], uses: int, tol: float, target: float) -> bool:
    """Whether the last correction ends the corrector.

    After a fresh factorization: below ``tol`` (Newton). A reused factorization converges
    linearly: it goes on to ``target`` (``POLISH * tol``, so that the closing Newton step,
    whose factors give the tangent and the sign of the determinant, is as close to the
    solution as full Newton's last one usually is; ``tol`` where it contracts slowly, next
    to a branch point), with a contraction of at most 1/2.
    """
    size = sizes[-1]
    if fresh:
        return size <= tol
    theta = size / sizes[-2] if len(sizes) > 1 and sizes[-2] > 0 else 0.0
    return size <= target and theta <= 0.5 or _contracted(sizes, uses, target)


def _contracted(sizes: list[float], uses: int, tol: float) -> bool:
    """A linearly converging corrector whose error left is below ``tol``.

    After three corrections with one factorization the contraction rate is estimated as
    the larger of the last two ratios; the error left after the last correction is about
    rate / (1 - rate) of it. Only a last correction within 10 ``tol`` is accepted so (one
    chord iteration saved, never more).
    """
    if uses < 3 or sizes[-1] > 10.0 * tol:
        return False
    rate = max(sizes[-1] / sizes[-2], sizes[-2] / sizes[-3])
    return rate <= 0.25 and sizes[-1] * rate / (1.0 - rate) <= tol


def _refresh(theta: float, fresh: bool, size: float, tol: float, opts, it: int) -> bool:
    """Whether to factorize again at the next iterate.

    After a Newton step that contracted by more than ``max_contraction`` (full Newton goes
    on), or a chord step at a rate that would not reach the tolerance within the iterations
    left (a chord correction that contracts too slowly is not even applied, see
    :meth:`~contband.continuation.corrector.Corrector._newton`).
    """
    if theta > opts.max_contraction or (theta >= 1.0 and not fresh):
        return True
    if theta <= 0.0:
        return False
    needed = math.log(tol / size) / math.log(theta)
    return it + needed > opts.max_iter
