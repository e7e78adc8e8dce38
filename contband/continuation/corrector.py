"""The corrector of a continuer, its tangent and the factorizations kept for chord steps.

Newton (or chord) on :math:`R(u, \\lambda) = 0` plus one linear constraint.

:class:`Corrector` is the part of a :class:`~contband.continuation._base.Continuer` that
owns the linear algebra and its counters; the rules of its chord steps are in
:mod:`contband.continuation.chord`. It never evaluates a problem outside its optional
``lam_bounds`` (:func:`lam_bounds`).
"""

from __future__ import annotations

import math

import numpy as np

from contband._core.errors import SingularJacobianError
from contband._core.linalg import Factorization, RowUpdate, bordered, factorize
from contband._core.protocols import ContinuationProblem
from contband.continuation.branch import Point
from contband.continuation.chord import (
    POLISH,
    REJECT,
    _borderline,
    _converged,
    _newton_count,
    _refresh,
)


class Corrector:
    """Corrector, tangent and kept factorizations (a part of ``Continuer``).

    Uses the continuer's ``newton`` options and its counters (``n_residual``,
    ``n_jacobian``, ``n_factorizations``) and state (``_last_lu``, ``_kept``,
    ``_step_iterations``, ``_locating``, ``_crossed``).
    """

    # -- shared linear algebra ------------------------------------------------------
    def _jac(self, problem: ContinuationProblem, u, lam):
        self.n_jacobian += 1
        return problem.jacobian(u, lam)

    def _factor(self, a, problem=None) -> Factorization:
        self.n_factorizations += 1
        # optional protocol members: blocks the factorization may eliminate on their own,
        # an ordering of the unknowns in which the Jacobian is banded, its levels
        return factorize(a, problem, overwrite=True)

    def _tangent(self, problem, u, lam, ref: np.ndarray, w: np.ndarray):
        """Unit tangent at ``(u, lam)`` oriented along ``ref``; also the det sign.

        Solves :math:`[J_u\\ J_\\lambda;\\ (W r)^T] t = [0; 1]` and normalises
        :math:`\\|t\\|_W = 1` (Allgower & Georg, ch. 2). The factorization is kept for the
        next corrector (:meth:`_reused`).
        """
        j_u, j_lam = self._jac(problem, u, lam)
        lu = self._factor(bordered(j_u, np.asarray(j_lam), ref * w * w), problem)
        rhs = np.zeros(problem.size + 1)
        rhs[-1] = 1.0
        raw = lu.solve(rhs)
        self._keep(problem, np.append(u, lam), lu, raw)
        t = raw / np.linalg.norm(raw * w)
        if np.dot(t * w, ref * w) < 0:
            t = -t
        return t, lu.det_sign

    # -- reused factorizations (chord steps) ---------------------------------------------
    #: Factorizations kept at recent points: the start of an event location and its last
    #: trial (each holds a factorization's memory).
    KEEP = 2

    def _keep(self, problem, z: np.ndarray, lu, t: np.ndarray) -> None:
        """Keep ``lu`` = factors of ``[J(z); r]`` and ``t = lu^{-1} e_{n+1}`` for chord steps."""
        if not self.newton.chord_for(problem.size):
            return
        self._kept = [k for k in self._kept if not (k[0] is problem and k[1] == z.tobytes())]
        self._kept.append((problem, z.tobytes(), z.copy(), lu, t))
        del self._kept[:-self.KEEP]

    def _reused(self, problem, point: Point, row: np.ndarray | None):
        """``(factorization of [J(point); row], point)`` from a kept one, or None.

        The kept factorization's bordering row is replaced by ``row`` (``None``: the fixed
        parameter, ``e_{n+1}``) without a new LU (:class:`~contband._core.bordered.RowUpdate`).
        Only for the trial steps of an event location: a step of the branch factorizes at
        its predictor, so that its first two corrections are Newton's and the step control
        sees the iterations full Newton would take
        (:func:`~contband.continuation.chord._newton_count`).
        """
        if not (self._locating and self.newton.chord_for(problem.size)):
            return None
        z = np.append(point.u, point.lam)
        key = z.tobytes()
        for k in self._kept:
            if k[0] is problem and k[1] == key:
                self._kept.remove(k)
                self._kept.append(k)  # most recently used last
                if row is None:
                    row = np.zeros(z.size)
                    row[-1] = 1.0
                try:
                    return RowUpdate(k[3], k[4], row), k[2]
                except SingularJacobianError:
                    return None
        return None

    def _newton(self, problem, z0: np.ndarray, row: np.ndarray | None, w: np.ndarray,
                chord=None):
        """Newton on :math:`R(z) = 0` plus the linear constraint ``row @ (z - z0) = 0``.

        With ``row = None`` the parameter is held fixed (natural corrector). ``chord`` is
        ``(factorization of [J; row] at z_c, z_c)`` from a nearby point to start from
        (:meth:`_reused`). With chord steps (:attr:`NewtonOptions.chord`) a factorization is
        reused while the corrections contract by ``max_contraction`` per iteration and computed
        again at the current iterate where they do not (Shamanskii); such a corrector ends
        with one Newton step from a fresh factorization, so its answer is as accurate as
        full Newton's. Returns ``(z, iterations)`` or ``(None, iterations)`` on failure.
        The last factorization of ``[J; row]`` is kept in ``self._last_lu``: one within
        the Newton tolerance of ``z`` (the tangent and the determinant sign are taken from
        it: one factorization per step of a chord corrector).
        """
        fixed = row is None
        if fixed:
            row = np.zeros(problem.size + 1)
            row[-1] = 1.0
        lo, hi = lam_bounds(problem)
        opts = self.newton
        self._step_iterations = None
        reuse = opts.chord_for(problem.size)
        lu = chord[0] if chord is not None and reuse else None
        inherited = lu is not None  # the factorization is the previous point's
        z = z0.copy()
        sizes: list[float] = []
        reused: list[bool] = []  # each applied correction: from a reused factorization
        it = growing = factorized = uses = 0
        pair, closing = "", False
        for _ in range(3 * opts.max_iter):  # solves, rejected chord corrections included
            if it >= opts.max_iter:
                break
            if not lo <= z[-1] <= hi:  # never evaluate outside the problem's domain
                self._crossed = lo if z[-1] < lo else hi
                return None, it + 1
            fresh = lu is None
            step = self._correction(problem, z, z0, row, fixed, lu)
            if step is None:
                return None, it + 1
            dz, lu = step
            size = float(np.linalg.norm(dz * w))
            if not np.isfinite(size):
                return None, it + 1
            tol = opts.tol * (1.0 + np.linalg.norm(z * w))
            if closing:
                # the closing Newton step. Larger than the tolerance, although the chord
                # iterate has converged (its error is below the last correction), it is
                # from a factorization next to a singular point (a branch point) and less
                # accurate than the chord iterate, which is kept (the fresh factors are
                # at it, for the tangent and the determinant sign)
                self._last_lu = lu
                return (self._apply(z, dz, z0, fixed) if size <= tol else z), it + 1
            theta = size / sizes[-1] if sizes and sizes[-1] > 0 else 0.0
            if not fresh and sizes:
                second = it == 1 and not inherited
                border = second and size > tol and _borderline(sizes[0], size, tol)
                if theta > REJECT or border:
                    # a reused factorization that contracts too slowly, or whose second
                    # correction cannot tell whether Newton's third is below tol (which
                    # decides whether the step grows): not applied; a Newton step from
                    # the same iterate instead
                    if inherited and not factorized and theta >= 1.0:
                        z, sizes, reused = z0.copy(), [], []  # the first one sent z off
                        it = 0
                    pair = "newton" if second else pair
                    lu = None
                    continue
                pair = pair or ("chord" if second else "")
            factorized += fresh
            uses = 1 if fresh else uses + 1  # corrections with the current factorization
            it += 1
            z = self._apply(z, dz, z0, fixed)
            sizes.append(size)
            reused.append(not fresh)
            if _converged(fresh, sizes, uses, tol, POLISH * tol):
                if not lo <= z[-1] <= hi:
                    self._crossed = lo if z[-1] < lo else hi
                    return None, it
                if reuse and not inherited:
                    # for the step control: the iterations full Newton would have taken
                    self._step_iterations = _newton_count(sizes, reused, pair, tol, it)
                if not fresh:
                    closing, lu = True, None
                    continue
                self._last_lu = lu
                return z, it
            if not reuse or _refresh(theta, fresh, size, POLISH * tol, opts, it):
                lu = None
            growing = growing + 1 if len(sizes) > 1 and size > sizes[-2] and fresh else 0
            if growing >= 3:
                return None, it
        return None, opts.max_iter

    def _correction(self, problem, z, z0, row, fixed: bool, lu):
        """``(dz, factorization)`` of one corrector iteration (factorized anew if no ``lu``).

        None where the residual is not finite or the matrix singular.
        """
        n = problem.size
        self.n_residual += 1
        if lu is None:  # the Jacobian first: a problem may keep the residual it computed
            j_u, j_lam = self._jac(problem, z[:n], z[-1])
        r = problem.residual(z[:n], z[-1])
        if not np.all(np.isfinite(r)):
            return None
        if lu is None:
            try:
                lu = self._factor(bordered(j_u, np.asarray(j_lam), row), problem)
            except SingularJacobianError:
                return None
        g = 0.0 if fixed else float(row @ (z - z0))
        return lu.solve(-np.append(r, g)), lu

    @staticmethod
    def _apply(z: np.ndarray, dz: np.ndarray, z0: np.ndarray, fixed: bool) -> np.ndarray:
        z = z + dz
        if fixed:
            z[-1] = z0[-1]  # exactly (the solve leaves rounding, e.g. -4e-34 at a bound)
        return z


def lam_bounds(problem) -> tuple[float, float]:
    """The problem's optional ``lam_bounds`` (closed domain of the parameter), else the reals."""
    bounds = getattr(problem, "lam_bounds", None)
    return (-math.inf, math.inf) if bounds is None else (float(bounds[0]), float(bounds[1]))
