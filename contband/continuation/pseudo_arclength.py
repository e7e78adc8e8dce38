"""Keller's pseudo-arclength continuation with a tangent predictor."""

from __future__ import annotations

from typing import final

import numpy as np

from contband._core.errors import SingularJacobianError
from contband.continuation._base import Continuer
from contband.continuation.branch import Point


@final
class PseudoArclength(Continuer):
    """Pseudo-arclength continuation (Keller; Allgower & Georg ch. 2; Seydel Eq. 4.22).

    Predictor :math:`z_p = z_i + \\Delta s\\, t_i`; corrector: Newton on

    .. math::

        R(u, \\lambda) = 0, \\qquad t_i^T W^2 (z - z_p) = 0,

    the hyperplane through the predictor orthogonal to the tangent in the weighted
    norm :math:`\\|z\\|_W = \\|W z\\|` (``W = diag(problem.scale)``). The new tangent
    solves :math:`[J_u\\ J_\\lambda; t_i^T W^2]\\, t = [0; 1]`, which also gives the sign of
    the determinant used to detect branch points. Folds are passed naturally.
    """

    def _step_impl(self, problem, point: Point, ds: float, w: np.ndarray):
        n = problem.size
        z0 = np.append(point.u, point.lam)
        zp = z0 + ds * point.tangent
        row = point.tangent * w * w
        # chord steps start from the factorization kept at the point, its row made t_i W^2
        z, it = self._newton(problem, zp, row, w, self._reused(problem, point, row))
        if z is None:
            return None, it
        # the corrector's last factorization is [J; t_i^T W^2] at the previous iterate,
        # within the Newton tolerance of the solution: it gives the new tangent directly,
        # and is kept for the next step's chord corrector
        lu = self._last_lu
        rhs = np.zeros(n + 1)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        self._keep(problem, z, lu, t)
        norm = np.linalg.norm(t * w)
        if not np.isfinite(norm) or norm == 0.0:
            try:
                t, det = self._tangent(problem, z[:n], z[-1], point.tangent, w)
            except SingularJacobianError:
                return None, it
        else:
            # oriented along the previous tangent by construction: its bordering row gives
            # (t_i W^2) . t = 1 > 0
            t, det = t / norm, lu.det_sign
        # the iterations the step control uses (full Newton's, modelled for chord steps)
        its = it if self._step_iterations is None else self._step_iterations
        return Point(z[:n], float(z[-1]), t, iterations=its, det_sign=det), it
