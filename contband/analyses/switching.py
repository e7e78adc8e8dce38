r"""Branch switching at simple branch points (and period doubling via its doubled branch).

At a simple branch point :math:`z^*` located by the sign change of
:math:`\det[J;\ t^TW^2]`, the null space of :math:`J = [J_u\ J_\lambda]` is two-dimensional:
it holds the tangent :math:`t_1` of the branch followed and the tangent :math:`t_2` of the
other branch. :math:`t_2` spans the (near) null space of the augmented matrix
:math:`A = [J;\ t_1^TW^2]`, found by inverse iteration with the LU factors of :math:`A`
(dense or sparse alike). The secondary branch starts with one pseudo-arclength step
along :math:`\pm t_2` and is then traced like any branch (same problem, events,
harmonic control and stability settings). This is the orthogonal-complement start of
Keller's method; for a pitchfork it is exact to first order, for a transcritical point
it is the usual approximation refined by the corrector.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from contband._core import threads
from contband._core.errors import ParameterError
from contband._core.linalg import bordered, factorize
from contband.analyses.tracer import make_continuer, trace
from contband.continuation.branch import Branch, Point


def second_tangent(problem, point: Point, iterations: int = 4) -> np.ndarray:
    """Unit tangent of the crossing branch at a branch point, W-orthogonal to ``point.tangent``."""
    w = np.asarray(problem.scale(point.u), dtype=float)
    t1 = point.tangent
    j_u, j_lam = problem.jacobian(point.u, point.lam)
    lu = factorize(bordered(j_u, np.asarray(j_lam), t1 * w * w), problem)
    v = np.random.default_rng(0).normal(size=t1.size) / w
    for _ in range(iterations):
        v = lu.solve(v)
        v -= np.dot(t1 * w, v * w) * t1
        v /= np.linalg.norm(v * w)
    return v


def _first_step(cont, problem, start: Point, ds: float, w: np.ndarray, what: str) -> Point:
    """One pseudo-arclength step from ``start`` along its tangent, halving ``ds`` on failure."""
    for _ in range(8):
        new, _ = cont.advance(problem, start, ds, w)
        if new is not None:
            new.ds, new.label = ds, ""
            return new
        ds *= 0.5
    raise ParameterError(f"could not take the first step onto the {what} branch")


@threads.managed
def switch_branch(branch: Branch, index: int | None = None, label: str = "BP", *,
                  direction: float = 1.0, ds: float | None = None,
                  max_points: int | None = None, name: str | None = None) -> Branch:
    """Follow the other branch through a branch point of ``branch``.

    Parameters
    ----------
    branch
        A branch computed in this session (its ``context`` holds the problem).
    index
        Index of the branch point in ``branch.points``; default: the first point
        labelled ``label``.
    direction
        ``+1`` or ``-1``: which way along the secondary tangent.
    ds
        First step (default: the step that led to the branch point, at least 10x the
        location tolerance).
    """
    ctx = branch.context
    if "holder" not in ctx:
        raise ParameterError("branch has no run-time context (was it loaded from a file?)")
    if index is None:
        found = branch.special(label)
        if not found:
            raise ParameterError(f"branch '{branch.name}' has no point labelled {label!r}")
        index = found[0][0]
    point = branch.points[index]
    problem = ctx["holder"]["by_size"].get(point.u.size)
    if problem is None:
        raise ParameterError("no problem of the branch point's size is known")
    t2 = direction * second_tangent(problem, point)
    step = ctx["step"]
    cont = make_continuer(ctx["continuer"], step, ctx["newton"], [])
    w = np.asarray(problem.scale(point.u), dtype=float)
    ds0 = ds if ds is not None else max(point.ds, cont.step.ds_min * 10)
    new = _first_step(cont, problem, Point(point.u, point.lam, t2), ds0, w, "secondary")
    out = trace(problem, new.u, new.lam, control=ctx["control"], continuer=ctx["continuer"],
                step=step if max_points is None else _with_max(cont.step, max_points),
                newton=ctx["newton"], events=[e for e in ctx["events"]],
                name=name or f"{branch.name}_from_{label}{index}",
                stability=ctx["stability"], start=new)
    out.settings.update(branch.settings)
    out.settings.update(switched_from=branch.name, switched_at=int(index))
    return out


def _with_max(step, max_points: int):
    return dataclasses.replace(step, max_points=max_points)


@threads.managed
def period_doubled_branch(branch: Branch, index: int | None = None, *,
                          direction: float = 1.0, ds: float | None = None,
                          max_points: int | None = None, name: str | None = None) -> Branch:
    """Follow the period-doubled branch born at a PD point of a forced ``branch``.

    The branch's problem is rebuilt for the :class:`~contband.systems.subharmonic.Subharmonic`
    system with base frequency :math:`\\omega/2` and ``2H`` harmonics; the PD solution
    embeds exactly (even harmonics), where it is a branch point whose second tangent
    (odd harmonics: the period-2T perturbation) starts the new branch.
    """
    from contband.analyses.problems import ForcedParameter, ForcedResponse
    from contband.discretizations.harmonic_balance import HarmonicBalance
    from contband.systems.subharmonic import Subharmonic

    ctx = branch.context
    if index is None:
        found = branch.special("PD")
        if not found:
            raise ParameterError(f"branch '{branch.name}' has no point labelled 'PD'")
        index = found[0][0]
    point = branch.points[index]
    prob = ctx["holder"]["by_size"][point.u.size]
    hb = prob.hb_at(point.lam)
    sub = Subharmonic(hb.system, 2)  # the system at the PD point
    hb2 = HarmonicBalance(sub, 2 * hb.n_harmonics)

    def embed(v):
        X = hb.coefficients(v)
        Y = np.zeros((2 * hb2.n_harmonics + 1, hb.n_dof))
        Y[0] = X[0]
        k = np.arange(1, hb.n_harmonics + 1)
        Y[2 * (2 * k) - 1], Y[2 * (2 * k)] = X[2 * k - 1], X[2 * k]
        return Y.ravel()

    if isinstance(prob, ForcedResponse):
        new_prob = ForcedResponse(hb2, prob.x_ref, prob.omega_ref / 2)
        # the parameter is the base frequency Omega = omega / 2
        lam0, dlam = point.lam / 2, point.tangent[-1] / 2
    elif isinstance(prob, ForcedParameter):
        new_prob = ForcedParameter(hb2, prob.name, prob.omega / 2, prob.x_ref, prob.p_ref)
        lam0, dlam = point.lam, point.tangent[-1]
    else:
        raise ParameterError("period doubling is followed for forced responses and forced "
                             "parameter continuation")
    u0 = embed(point.u)
    t_emb = np.append(embed(point.tangent[:-1]), dlam)
    w = np.asarray(new_prob.scale(u0), dtype=float)
    t_emb /= np.linalg.norm(t_emb * w)
    p0 = Point(u0, lam0, t_emb, s=point.s, ds=point.ds, label="PD")
    t2 = direction * second_tangent(new_prob, p0)
    cont = make_continuer(ctx["continuer"], ctx["step"], ctx["newton"], [])
    ds0 = ds if ds is not None else max(point.ds, cont.step.ds_min * 10)
    new = _first_step(cont, new_prob, Point(u0, lam0, t2), ds0, w, "period-doubled")
    events = list(ctx["events"])
    if isinstance(prob, ForcedResponse):  # frequency bounds of the original are in omega
        events = []
    control = ctx["control"]
    control2 = dataclasses.replace(control, h_start=2 * hb.n_harmonics,
                                   h_min=2 * hb.n_harmonics,
                                   h_max=max(2 * hb.n_harmonics, control.h_max))
    out = trace(new_prob, new.u, new.lam, control=control2, continuer=ctx["continuer"],
                step=ctx["step"] if max_points is None else _with_max(cont.step, max_points),
                newton=ctx["newton"], events=events,
                name=name or f"{branch.name}_PD{index}", stability=ctx["stability"],
                start=new)
    out.settings.update(branch.settings)
    out.settings.update(period_doubled_from=branch.name, switched_at=int(index),
                        subharmonic_ratio=2)
    return out
