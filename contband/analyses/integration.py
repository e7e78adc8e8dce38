r"""Time integration of a :class:`~contband.systems._base.System` in first-order form.

The equation of motion :math:`M\ddot q + (C - \xi M_\xi)\dot q + Kq + f_{nl}(q, \dot q) =
f_{ext}(t)` (with the EPMC term of a free-vibration solution, zero for forced ones) is
written for :math:`z = (q, v)`, :math:`v = \dot q`:

.. math::

    \dot q = v, \qquad
    \dot v = M^{-1}\left[f_{ext}(t) - f_{nl}(q, v)\right] - M^{-1}Kq - M^{-1}(C - \xi M_\xi)v,

and integrated by scipy's implicit Runge--Kutta (``Radau``, order 5, L-stable) or
``BDF`` with the exact Jacobian

.. math::

    J = \begin{bmatrix} 0 & I \\ -M^{-1}(K + \partial f_{nl}/\partial q) &
        -M^{-1}(C - \xi M_\xi + \partial f_{nl}/\partial\dot q) \end{bmatrix},

dense (:math:`M^{-1}` of a consistent FE mass is dense), or sparse when the mass matrix
is diagonal and the model large. :class:`Orbit` evaluates a harmonic-balance solution
at any time. Used by :mod:`contband.analyses.verify`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from contband._core.errors import ParameterError
from contband._core.resources import require_memory
from contband.systems._base import System

#: Largest first-order state (2 n) integrated with a dense Jacobian.
DENSE_MAX = 4000
#: Smallest first-order state for which a diagonal mass selects the sparse Jacobian.
SPARSE_MIN = 400
#: Methods of :func:`scipy.integrate.solve_ivp` that use the Jacobian (stiff, implicit).
METHODS = ("Radau", "BDF")


def _dense(a) -> np.ndarray:
    return a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)


def _full(a) -> np.ndarray:
    return a.toarray() if sp.issparse(a) else a


def _is_diagonal(a) -> bool:
    if sp.issparse(a):
        c = a.tocoo()
        return bool(np.all((c.row == c.col) | (c.data == 0)))
    a = np.asarray(a)
    return not np.any(a - np.diag(np.diag(a)))


class FirstOrder:
    """Right-hand side and exact Jacobian of a system in first-order form.

    Parameters
    ----------
    system
        The model (its matrices must be constant: no harmonic operator beyond a static
        one, checked by the caller).
    omega
        Base angular frequency of the excitation harmonics (``tau = omega t``).
    xi
        EPMC damping of a free-vibration solution (term :math:`-\\xi M_\\xi\\dot q`).
    sparse
        Sparse Jacobian; default: when the mass matrix is diagonal and ``2 n`` is at
        least :data:`SPARSE_MIN`, or with ``leading``. A non-diagonal mass needs a dense
        one otherwise (refused above :data:`DENSE_MAX` states, with the reason).
    leading
        For a mass matrix :math:`[M_{SS}, 0;\\ M_{AS}, M_{AA}]` with :math:`M_{AA}`
        diagonal on the DOFs after the first ``leading`` ones (auxiliary coordinates,
        e.g. the fluid modes of the band's state model, which carry no nonlinear force):
        integrate :math:`y = Pq`, :math:`y_A = q_A + M_{AA}^{-1}M_{AS}q_S`, whose mass
        matrix is block diagonal, so that :math:`M^{-1}` and the Jacobian stay sparse
        (:math:`M_{SS}^{-1}` is dense but small). The leading DOFs are unchanged.
    """

    def __init__(self, system: System, omega: float, xi: float = 0.0,
                 sparse: bool | None = None, leading: int | None = None) -> None:
        n = self.n = system.n_dof
        m, k, c = (system.mass(), system.stiffness(), system.damping())
        if xi:
            c = _dense(c) - xi * _dense(system.epmc_matrix())
        self._pr, self._pc = (np.asarray(a) for a in system.tangent_pattern)
        self._lift, self.leading = None, leading
        if leading is not None:
            m, k, c = self._split(int(leading), m, k, c)
            sparse = True
        diagonal = leading is not None or _is_diagonal(m)
        if sparse is None:
            sparse = diagonal and 2 * n >= SPARSE_MIN
        if sparse and not diagonal:
            raise ParameterError("a sparse first-order Jacobian needs a diagonal mass matrix")
        if not sparse and 2 * n > DENSE_MAX:
            raise ParameterError(
                f"model '{system.name}' has {n} DOFs: its first-order form ({2 * n} states, "
                f"more than {DENSE_MAX}) with a non-diagonal mass matrix would need a dense "
                "Jacobian; verify a coarser model")
        self.sparse = bool(sparse)
        if not sparse:  # J, the real and complex LUs of Radau, and the products
            require_memory(6 * 16.0 * (2 * n) ** 2, f"the time integration of {2 * n} states")
        self.system, self.omega, self.xi = system, float(omega), float(xi)
        if sparse:
            minv = self._sparse_inverse(m, leading)
            self._minv = minv
            self._aq = (minv @ sp.csr_matrix(k)).tocsr()
            self._av = (minv @ sp.csr_matrix(c)).tocsr()
        else:
            lu = sla.lu_factor(_dense(m))
            minv = sla.lu_solve(lu, np.eye(n))
            self._minv = minv
            self._aq = minv @ _dense(k)
            self._av = minv @ _dense(c)
        me = system.epmc_matrix()
        if leading is None:
            self._ame = (minv @ sp.csr_matrix(me)).tocsr() if sparse else minv @ _dense(me)
        else:
            self._ame = None
        exc = system.excitation()
        self._k = np.array([e.harmonic for e in exc], dtype=float)
        self._gc = np.array([self._minv @ np.asarray(e.cos, float) for e in exc]).reshape(-1, n)
        self._gs = np.array([self._minv @ np.asarray(e.sin, float) for e in exc]).reshape(-1, n)
        self._nl = system.is_nonlinear
        self.n_rhs = self.n_jac = 0

    def _split(self, ns: int, m, k, c):
        """Matrices of :math:`y = Pq` (see ``leading``): ``M P^{-1}, K P^{-1}, C P^{-1}``."""
        m, k, c = _dense(m), _dense(k), _dense(c)
        n = self.n
        if not 0 < ns < n:
            raise ParameterError(f"leading must be between 1 and {n - 1}, got {ns}")
        maa = m[ns:, ns:]
        if np.any(m[:ns, ns:]) or not _is_diagonal(maa) or np.any(np.diag(maa) == 0):
            raise ParameterError("leading needs a mass matrix [M_SS, 0; M_AS, M_AA] with "
                                 "M_AA diagonal")
        if np.any(self._pr >= ns) or np.any(self._pc >= ns):
            raise ParameterError("leading needs the nonlinear force on the leading DOFs only")
        lift = m[ns:, :ns] / np.diag(maa)[:, None]  # y_A = q_A + lift q_S
        self._lift, self._ns = lift, ns

        def right(a):  # a P^{-1}, P^{-1} = [I, 0; -lift, I]
            out = a.copy()
            out[:, :ns] -= a[:, ns:] @ lift
            return out

        mm = right(m)
        mm[ns:, :ns] = 0.0  # M_AS - M_AA lift = 0 exactly
        return mm, right(k), right(c)

    def _sparse_inverse(self, m, leading):
        if leading is None:
            return sp.diags(1.0 / sp.csr_matrix(m).diagonal(), format="csr")
        ns = self._ns
        inv_s = sla.inv(m[:ns, :ns])
        return sp.block_diag([sp.csr_matrix(inv_s), sp.diags(1.0 / np.diag(m)[ns:])],
                             format="csr")

    def to_state(self, z: np.ndarray) -> np.ndarray:
        """Integrated state of physical states ``z = (q, v)`` (last axis ``2 n``)."""
        z = np.array(z, dtype=float)
        if self._lift is not None:
            n, ns = self.n, self._ns
            for off in (0, n):
                z[..., off + ns:off + n] += z[..., off:off + ns] @ self._lift.T
        return z

    def _physical(self, y: np.ndarray) -> np.ndarray:
        """Displacements ``q = P^{-1} y_q`` of integrated displacements ``y_q``."""
        if self._lift is None:
            return y
        q = y.copy()
        q[self._ns:] -= self._lift @ y[:self._ns]
        return q

    @property
    def size(self) -> int:
        """Number of first-order states, ``2 n``."""
        return 2 * self.n

    def _forcing(self, t: float) -> np.ndarray:
        if not self._k.size:
            return np.zeros(self.n)
        ph = self._k * self.omega * t
        return np.cos(ph) @ self._gc + np.sin(ph) @ self._gs

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        """:math:`\\dot z` at time ``t``."""
        self.n_rhs += 1
        n = self.n
        q, v = z[:n], z[n:]
        a = self._forcing(t) - self._aq @ q - self._av @ v
        if self._nl:
            qq, vv = self._physical(q), self._physical(v)
            a -= self._minv @ self.system.nonlinear_force(qq[None, :], vv[None, :])[0]
        return np.concatenate([v, a])

    def _tangent(self, values) -> sp.csr_matrix:
        n = self.n
        return sp.csr_matrix((np.asarray(values)[0], (self._pr, self._pc)), shape=(n, n))

    def jacobian(self, t: float, z: np.ndarray):
        """Exact :math:`\\partial\\dot z/\\partial z` (dense array or sparse CSC)."""
        self.n_jac += 1
        n = self.n
        q, v = z[:n], z[n:]
        jq, jv = self._aq, self._av
        if self._nl:  # with leading: the tangent acts on q_S = y_S only
            qq, vv = self._physical(q), self._physical(v)
            dq, dv = self.system.nonlinear_tangent(qq[None, :], vv[None, :])
            tq = self._tangent(dq)
            jq = jq + (self._minv @ tq if self.sparse else (tq.T @ self._minv.T).T)
            if dv is not None:
                tv = self._tangent(dv)
                jv = jv + (self._minv @ tv if self.sparse else (tv.T @ self._minv.T).T)
        if self.sparse:
            return sp.bmat([[None, sp.identity(n)], [-jq, -jv]], format="csc")
        out = np.zeros((2 * n, 2 * n))
        out[:n, n:] = np.eye(n)
        out[n:, :n] = -jq
        out[n:, n:] = -jv
        return out

    # -- copies integrated together (Newton shooting, contband.analyses.shooting) --------
    def rhs_batch(self, t: float, y: np.ndarray, dxi: np.ndarray) -> np.ndarray:
        """:math:`\\dot z` of ``m`` copies (``y`` flattened ``(m, 2 n)``).

        Copy ``i`` has the EPMC damping ``xi + dxi[i]``.
        """
        n = self.n
        z = y.reshape(-1, 2 * n)
        q, v = z[:, :n], z[:, n:]
        a = self._forcing(t)[None, :] - q @ self._aq.T - v @ self._av.T
        a += dxi[:, None] * (v @ self._ame.T)
        if self._nl:
            a -= self.system.nonlinear_force(q, v) @ self._minv.T
        return np.hstack([v, a]).ravel()

    def jacobian_batch(self, t: float, y: np.ndarray, dxi: np.ndarray) -> sp.csc_matrix:
        """Exact Jacobian of :meth:`rhs_batch`: block diagonal, one block per copy."""
        n = self.n
        z = y.reshape(-1, 2 * n)
        m = z.shape[0]
        dq = dv = None
        if self._nl:
            dq, dv = self.system.nonlinear_tangent(z[:, :n], z[:, n:])
        aq, av, ame = (_full(a) for a in (self._aq, self._av, self._ame))
        minv = _full(self._minv)
        blocks = np.zeros((m, 2 * n, 2 * n))
        blocks[:, :n, n:] = np.eye(n)
        blocks[:, n:, :n] = -aq
        blocks[:, n:, n:] = -av + dxi[:, None, None] * ame
        if dq is not None:
            tq = np.zeros((m, n, n))
            np.add.at(tq, (slice(None), self._pr, self._pc), dq)
            blocks[:, n:, :n] -= minv @ tq
            if dv is not None:
                tv = np.zeros((m, n, n))
                np.add.at(tv, (slice(None), self._pr, self._pc), dv)
                blocks[:, n:, n:] -= minv @ tv
        return sp.block_diag(list(blocks), format="csc")

    def integrate(self, z0: np.ndarray, t_end: float, *, method: str = "Radau",
                  rtol: float = 1e-9, atol=1e-12, events=None):
        """``solve_ivp`` from ``z0`` at ``t = 0`` to ``t_end``, with dense output."""
        if method not in METHODS:
            raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        return solve_ivp(self.rhs, (0.0, float(t_end)), np.asarray(z0, dtype=float),
                         method=method, rtol=rtol, atol=atol, jac=self.jacobian,
                         dense_output=True, events=events)


class Orbit:
    """A harmonic-balance solution as a function of time.

    :math:`q(\\tau) = a_0 + \\sum_k a_k\\cos k\\tau + b_k\\sin k\\tau` with
    :math:`\\tau = \\omega t` (the HB layout: rows :math:`a_0, a_1, b_1, \\ldots`).
    """

    def __init__(self, X: np.ndarray, omega: float) -> None:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] % 2 != 1:
            raise ValueError(f"X must have shape (2H + 1, n_dof), got {X.shape}")
        self.X, self.omega = X, float(omega)
        self.n_harmonics = (X.shape[0] - 1) // 2
        self._k = np.arange(1, self.n_harmonics + 1, dtype=float)

    @property
    def period(self) -> float:
        """:math:`T = 2\\pi/|\\omega|`."""
        return 2.0 * np.pi / abs(self.omega)

    def at_phase(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """``q(tau)`` and ``v(tau) = omega dq/dtau``, shapes ``(len(tau), n_dof)``."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        ph = np.outer(tau, self._k)
        c, s = np.cos(ph), np.sin(ph)
        a, b = self.X[1::2], self.X[2::2]
        q = self.X[0] + c @ a + s @ b
        v = self.omega * ((c * self._k) @ b - (s * self._k) @ a)
        return q, v

    def state(self, tau: float = 0.0) -> np.ndarray:
        """First-order state ``(q, v)`` at phase ``tau``."""
        q, v = self.at_phase([tau])
        return np.concatenate([q[0], v[0]])

    def oscillation(self, dofs, samples: int | None = None) -> float:
        """:math:`\\max_{\\tau, j}|q_j(\\tau) - a_{0,j}|` over ``dofs`` (static offset excluded)."""
        m = samples or 16 * (2 * self.n_harmonics + 1)
        q, _ = self.at_phase(np.linspace(0.0, 2.0 * np.pi, m, endpoint=False))
        return float(np.max(np.abs(q[:, dofs] - self.X[0, dofs]))) if len(dofs) else 0.0


__all__ = ["DENSE_MAX", "METHODS", "FirstOrder", "Orbit"]
