r"""Newton shooting: the periodic orbit of the time-integrated model next to an HB state.

The flow map :math:`\varphi_T` of the first-order model
(:class:`~contband.analyses.integration.FirstOrder`) is integrated together with
:math:`2n` (free vibration: :math:`2n + 1`) perturbed copies, whose differences give the
monodromy matrix :math:`\Phi = \partial\varphi_T/\partial z` (and
:math:`\partial\varphi_T/\partial\xi`) by forward differences; the copies share the
integrator's steps, so their differences are far more accurate than the integrator's
tolerance. Newton's method then solves

* forced: :math:`\varphi_T(z) - z = 0` (:math:`T` fixed by the excitation);
* free: :math:`\varphi_T(z; \xi) - z = 0` with the unknowns :math:`z, T, \xi` and two
  conditions, the phase :math:`v_r(0) = v_{HB,r}(0)` and the amplitude
  :math:`q_r(0) = q_{HB,r}(0)` on the reference DOF; the EPMC damping :math:`\xi` is the
  unfolding unknown that makes a conservative family regular (as in the HB problem),
  and converges to zero there.

From the HB state the first step removes the HB error; one more confirms it. The result
is the true periodic orbit of the model (to the integrator's accuracy) at the HB
point's frequency (forced) or amplitude (free), and its Floquet multipliers
(eigenvalues of :math:`\Phi`), both independent of harmonic balance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from contband.analyses.integration import FirstOrder

#: Largest first-order state (2 n) shot (the copies make it 2 n (2 n + 2) states).
SHOOT_MAX = 200
#: Perturbation of the copies, in units of ``atol``: below it, so that the copies do
#: not drive the step size (a perturbation of a stiff mode would otherwise have to be
#: resolved); their differences stay accurate because every copy takes the same steps
#: (the derivative of the discrete flow, "internal numerical differentiation").
EPS = 0.1


@dataclass
class Shot:
    """The periodic orbit found by :func:`shoot`.

    Attributes
    ----------
    z, period, xi
        Initial state on the orbit, its period and (free vibration) EPMC damping.
    multipliers
        Eigenvalues of the monodromy matrix at the last iterate (at the starting state
        when Newton did not converge).
    iterations
        Newton steps taken.
    converged
        The last step was below ``step_tol``.
    message
        Why it did not converge, else ``""``.
    """

    z: np.ndarray
    period: float
    xi: float
    multipliers: np.ndarray
    iterations: int
    converged: bool
    message: str = ""


def _flow(fo: FirstOrder, z: np.ndarray, period: float, dxi0: float, eps: np.ndarray,
          eps_xi: float | None, atol: np.ndarray, rtol: float, method: str):
    """``phi_T(z)``, :math:`\\Phi` and :math:`\\partial\\varphi_T/\\partial\\xi` (or None)."""
    n2 = fo.size
    copies = [z] + [z + e for e in np.diag(eps)] + ([z] if eps_xi is not None else [])
    dxi = np.full(len(copies), dxi0)
    if eps_xi is not None:
        dxi[-1] += eps_xi
    y0 = np.concatenate(copies)
    sol = solve_ivp(lambda t, y: fo.rhs_batch(t, y, dxi), (0.0, period), y0, method=method,
                    rtol=rtol, atol=np.tile(atol, len(copies)), t_eval=[period],
                    jac=lambda t, y: fo.jacobian_batch(t, y, dxi))
    if sol.status != 0 or sol.y.shape[1] != 1 or not np.all(np.isfinite(sol.y)):
        return None, None, None, sol.message
    zt = sol.y[:, 0].reshape(len(copies), n2)
    phi = (zt[1:n2 + 1] - zt[0]).T / eps
    dxi_col = (zt[-1] - zt[0]) / eps_xi if eps_xi is not None else None
    return zt[0], phi, dxi_col, ""


def shoot(fo: FirstOrder, z0: np.ndarray, period: float, scale: np.ndarray, *,
          free: bool, ref: int, atol: np.ndarray, rtol: float, method: str = "Radau",
          step_tol: float = 1e-7, max_iter: int = 8) -> Shot:
    """Newton shooting from ``z0`` (see the module docstring).

    Parameters
    ----------
    fo
        The first-order model (its ``xi`` is the starting EPMC damping).
    z0, period
        The HB state and period.
    scale
        Size of each state on the orbit (the steps are measured in it).
    free
        Autonomous: the period and ``xi`` are unknowns, with phase and amplitude
        conditions on DOF ``ref``.
    atol, rtol, method
        Integrator settings (``atol`` per state).
    step_tol
        Converged when the Newton step is below this (relative to ``scale``).
    """
    n, n2 = fo.n, fo.size
    z, T, dxi = np.array(z0, dtype=float), float(period), 0.0
    eps = EPS * rtol * scale  # below atol: the copies do not drive the step size
    eps_xi = EPS * rtol * max(abs(fo.omega), 1e-300) if free else None
    mu = np.array([], dtype=complex)
    q_ref, v_ref = z0[ref], z0[n + ref]
    for it in range(1, max_iter + 1):
        zt, phi, dxi_col, why = _flow(fo, z, T, dxi, eps, eps_xi, atol, rtol, method)
        if zt is None:
            return Shot(z, T, fo.xi + dxi, mu, it, False, f"integration failed: {why}")
        mu = np.linalg.eigvals(phi)
        if it == 1:
            mu0 = mu  # at the HB state: returned if Newton does not converge
        r = zt - z
        if free:
            a = np.zeros((n2 + 2, n2 + 2))
            a[:n2, :n2] = phi - np.eye(n2)
            a[:n2, n2] = fo.rhs(T, zt)  # d phi_T / dT
            a[:n2, n2 + 1] = dxi_col
            a[n2, n + ref] = a[n2 + 1, ref] = 1.0
            b = -np.concatenate([r, [z[n + ref] - v_ref, z[ref] - q_ref]])
        else:
            a, b = phi - np.eye(n2), -r
        try:
            d = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            return Shot(z, T, fo.xi + dxi, mu0, it, False,
                        "the shooting matrix is singular (a multiplier at +1: a fold?)")
        step = float(np.max(np.abs(d[:n2] / scale)))
        if free:  # the period and the EPMC damping (a rate: relative to |omega|)
            step = max(step, abs(d[n2]) / T, abs(d[n2 + 1]) / abs(fo.omega))
        if not np.isfinite(step) or step > 0.1:
            return Shot(z, T, fo.xi + dxi, mu0, it, False,
                        f"Newton step {step:.2g} of the amplitude: no orbit nearby (a fold, "
                        "where Phi - I is singular?)")
        z = z + d[:n2]
        if free:
            T, dxi = T + d[n2], dxi + d[n2 + 1]
        if step <= step_tol:
            return Shot(z, T, fo.xi + dxi, mu, it, True)
    return Shot(z, T, fo.xi + dxi, mu0, max_iter, False,
                f"not converged in {max_iter} Newton steps")


__all__ = ["SHOOT_MAX", "Shot", "shoot"]
