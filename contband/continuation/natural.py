"""Natural-parameter continuation: step the parameter, correct the unknowns."""

from __future__ import annotations

from typing import final

import numpy as np

from contband._core.errors import SingularJacobianError
from contband.continuation._base import Continuer
from contband.continuation.branch import Point


@final
class NaturalParameter(Continuer):
    """Natural-parameter continuation with a tangent predictor.

    The parameter is stepped by :math:`\\Delta\\lambda = \\pm\\Delta s / w_\\lambda` in the
    direction of the tangent and the unknowns are corrected at fixed :math:`\\lambda`.
    Cannot pass folds: there the corrector fails, the step shrinks and the branch
    ends with ``Status.STEP_TOO_SMALL`` (use :class:`PseudoArclength`).
    """

    def _step_impl(self, problem, point: Point, ds: float, w: np.ndarray):
        n = problem.size
        t = point.tangent
        if abs(t[-1]) < 1e-14:
            return None, 0
        dlam = np.sign(t[-1]) * ds / w[-1]
        zp = np.append(point.u + dlam * t[:n] / t[-1], point.lam + dlam)
        # a chord corrector from the point's kept factorization
        z, it = self._newton(problem, zp, None, w, self._reused(problem, point, None))
        if z is None:
            return None, it
        if self.newton.chord_for(problem.size):
            tn, det = self._tangent_from_last(problem, z, t, w)
        else:
            tn = None
        if tn is None:
            try:
                tn, det = self._tangent(problem, z[:n], z[-1], t, w)
            except SingularJacobianError:
                return None, it
        its = it if self._step_iterations is None else self._step_iterations
        return Point(z[:n], float(z[-1]), tn, iterations=its, det_sign=det), it

    def _tangent_from_last(self, problem, z: np.ndarray, ref: np.ndarray, w: np.ndarray):
        """Tangent and det sign from the corrector's last factorization of ``[J; e_{n+1}]``.

        With :math:`\\hat t = [J; e_{n+1}^T]^{-1}e_{n+1}` (so :math:`J\\hat t = 0`) the
        tangent is :math:`\\hat t` normalised, and :math:`[J; (Wr)^T]` differs from the
        factorized matrix in its last row only: its determinant sign is that of the
        factorization times the sign of :math:`(Wr)^T\\hat t`. ``(None, 0)`` where
        :math:`\\hat t_\\lambda` vanishes (no tangent from a fixed parameter: a fold).
        """
        lu = self._last_lu
        rhs = np.zeros(z.size)
        rhs[-1] = 1.0
        raw = lu.solve(rhs)
        norm = float(np.linalg.norm(raw * w))
        cos = float(np.dot(raw * w, ref * w))
        if not np.isfinite(norm) or norm == 0.0 or abs(cos) < 1e-8 * norm:
            return None, 0
        self._keep(problem, z, lu, raw)
        sign = 1.0 if cos > 0 else -1.0
        return sign * raw / norm, lu.det_sign * int(sign)
