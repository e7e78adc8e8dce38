r"""Two-parameter continuation of folds (limit points) of forced responses.

A fold of the forced response :math:`R(x, \omega; p) = 0` is a point where the HB
Jacobian :math:`J_x = \partial R/\partial x` is singular. As a second parameter
:math:`p` (any continuable system parameter, e.g. the force amplitude) varies, the
folds trace a curve in :math:`(x, \omega, p)`; its projection on :math:`(p, \omega)` is
the boundary of the region where the response is multivalued (where it jumps).

The curve is followed with the minimally augmented system (Govaerts, *Numerical
Methods for Bifurcations of Dynamical Equilibria*, SIAM 2000, §3.4; the same system as
MatCont's and BifurcationKit's fold continuation): unknowns :math:`y = (x, \omega)`,
parameter :math:`p`, equations

.. math::

    R(x, \omega, p) = 0, \qquad g(x, \omega, p) = 0, \qquad
    \begin{bmatrix} J_x & b \\ c^T & 0 \end{bmatrix}
    \begin{bmatrix} v \\ g \end{bmatrix} = \begin{bmatrix} 0 \\ 1 \end{bmatrix},

where :math:`b` and :math:`c` approximate the left and right null vectors of
:math:`J_x`. The bordered matrix is regular near the fold and :math:`g = 0` exactly
when :math:`J_x` is singular, whatever the borders, so they are refreshed at every
accepted point (:math:`c \leftarrow v/|v|`, :math:`b \leftarrow w/|w|`), which keeps the
bordered matrix well conditioned without moving the curve. With :math:`w` from the
transposed system :math:`[J_x^T\ c;\ b^T\ 0][w; g] = [0; 1]`,

.. math::

    \frac{\partial g}{\partial z} = -w^T \frac{\partial J_x}{\partial z} v
    \qquad (z \in \{x_1, \ldots, x_n, \omega, p\}).

All of these derivatives are obtained at once from the symmetry of second derivatives,
:math:`w^T (\partial J_x/\partial z) v = \frac{d}{d\varepsilon} w^T J_z(x + \varepsilon v)`
with :math:`J_z = [J_x,\ \partial R/\partial\omega,\ \partial R/\partial p]`, by a central
difference with :math:`\varepsilon = \pm h`, :math:`h = \epsilon_{mach}^{1/3}
\max(|x|, x_{ref}) / |v|`: two extra HB Jacobians per Newton step. The residual
:math:`g` is computed from exact Jacobians, so the located fold curve is exact to the
solver tolerance; only the Jacobian of the augmented system is approximate (error
:math:`O(h^2)`; zero up to rounding for polynomial nonlinearities up to degree 3,
whose :math:`J_x` is quadratic in :math:`x`), which affects Newton's convergence rate,
not the solution.

A cusp (CP) is a fold of the fold curve with respect to :math:`p`: the
:math:`p`-component of the tangent changes sign there. It is located and labelled like
any event and passed by pseudo-arclength continuation.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core import threads
from contband._core.checks import flag, numbers_list, show, text
from contband._core.errors import ParameterError, SingularJacobianError
from contband._core.linalg import bordered
from contband.analyses._common import (
    check_arguments,
    check_range,
    control_settings,
    controlled,
    refuse_unused_harmonic_options,
    resolve_step,
)
from contband.analyses.branches import join
from contband.analyses.events import cusp_event, fold_curve_events
from contband.analyses.limits import Limits
from contband.analyses.problems import (
    _augment,
    _coefficient_weights,
    _HBProblem,
    _ParameterMixin,
)
from contband.analyses.starts import fold_start
from contband.analyses.tracer import trace
from contband.continuation._base import branch_point_event
from contband.continuation.branch import Branch, Point
from contband.continuation.options import NewtonOptions, StepOptions
from contband.continuation.pseudo_arclength import PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems._base import System

#: Relative step of the central difference of the Jacobian along the null vector:
#: the cube root of the machine epsilon balances truncation O(h^2) and rounding O(eps/h).
FD_RELATIVE_STEP = float(np.finfo(float).eps ** (1.0 / 3.0))


class _BorderedLU:
    """LU factors of :math:`A = [J_x\\ b;\\ c^T\\ 0]` for solves with :math:`A` and :math:`A^T`.

    Dense LAPACK or sparse SuperLU like :class:`~contband._core.linalg.Factorization`,
    which has no transposed solve; one factorization serves :math:`v` and :math:`w`.
    """

    def __init__(self, j_x, b: np.ndarray, c: np.ndarray) -> None:
        a = bordered(j_x, b, np.append(c, 0.0))
        self.sparse = sp.issparse(a)
        data = a.data if self.sparse else a
        if not np.all(np.isfinite(data)):
            raise SingularJacobianError("the bordered fold matrix contains NaN or inf")
        if self.sparse:
            try:
                self._lu = spla.splu(sp.csc_matrix(a))
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise SingularJacobianError(str(exc)) from None
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                self._lu = sla.lu_factor(a, check_finite=False)
            if np.any(np.diag(self._lu[0]) == 0.0):
                raise SingularJacobianError("the bordered fold matrix is exactly singular")

    def solve(self, rhs: np.ndarray, transposed: bool = False) -> np.ndarray:
        """Solve :math:`A y = r` (or :math:`A^T y = r`)."""
        if self.sparse:
            return self._lu.solve(np.asarray(rhs, dtype=float), trans="T" if transposed else "N")
        return sla.lu_solve(self._lu, rhs, trans=1 if transposed else 0, check_finite=False)


class FoldProblem(_ParameterMixin, _HBProblem):
    """Folds of a forced response: :math:`(R, g)(x, \\omega; p) = 0`, continued in ``p``.

    Satisfies :class:`~contband._core.protocols.ContinuationProblem` with unknowns
    ``u = [x, omega]`` (size ``hb.size + 1``) and parameter ``lam = p``. The harmonic
    count is fixed (no ``resized``): the fold curve is traced with the :math:`H` of
    ``hb``.

    Parameters
    ----------
    hb
        Discretization of the forced system (the parameter is set per point).
    name
        Continuable system parameter :math:`p`.
    b, c
        Initial column and row borders (approximate left and right null vectors of
        :math:`J_x`); normalised here and replaced by :meth:`refresh`.
    x_ref, omega_ref, p_ref
        Typical sizes of the coefficients, the frequency and the parameter (weights
        of the arclength norm, and :math:`x_{ref}` bounds the difference step from below).
    """

    def __init__(self, hb: HarmonicBalance, name: str, b: np.ndarray, c: np.ndarray,
                 x_ref: float, omega_ref: float, p_ref: float) -> None:
        hb.system.require_continuable(name)
        w = np.concatenate([_coefficient_weights(hb) / x_ref, [1.0 / omega_ref, 1.0 / p_ref]])
        super().__init__(hb, w)
        self.name, self.x_ref, self.omega_ref, self.p_ref = name, x_ref, omega_ref, p_ref
        self.set_borders(b, c)

    @property
    def size(self) -> int:
        """HB coefficients plus :math:`\\omega`."""
        return self.hb.size + 1

    def set_borders(self, b: np.ndarray, c: np.ndarray) -> None:
        """Use the borders ``b`` (column) and ``c`` (row), normalised to unit length."""
        self.b = np.asarray(b, dtype=float) / np.linalg.norm(b)
        self.c = np.asarray(c, dtype=float) / np.linalg.norm(c)
        self._key: tuple | None = None  # the cached solve used the old borders

    def _solve(self, u: np.ndarray, lam: float):
        """HB evaluation, bordered LU, :math:`v` and :math:`g` at ``(u, lam)`` (cached).

        The continuer asks for the residual and then the Jacobian at the same point;
        both use one evaluation and one factorization.
        """
        key = (np.asarray(u, dtype=float).tobytes(), float(lam))
        if key != self._key:
            ev = self.hb_at(lam).evaluate(u[:-1], u[-1], jacobian=True, parameter=self.name)
            lu = _BorderedLU(ev.jac_x, self.b, self.c)
            rhs = np.zeros(self.hb.size + 1)
            rhs[-1] = 1.0
            sol = lu.solve(rhs)
            self._cached = (ev, lu, sol[:-1], float(sol[-1]))
            self._key = key
        return self._cached

    def residual(self, u, lam):
        """:math:`[R; g]`; NaN where the bordered matrix is singular (the step is retried)."""
        try:
            ev, _, _, g = self._solve(u, lam)
        except SingularJacobianError:
            return np.full(self.size, np.nan)
        return np.append(ev.residual, g)

    def null_vectors(self, u, lam) -> tuple[np.ndarray, np.ndarray, float]:
        """:math:`(v, w, g)`: solutions of the bordered system and its transpose, test value."""
        _, lu, v, g = self._solve(u, lam)
        rhs = np.zeros(self.hb.size + 1)
        rhs[-1] = 1.0
        return v, lu.solve(rhs, transposed=True)[:-1], g

    def difference_step(self, x: np.ndarray, v: np.ndarray) -> float:
        """:math:`h`: the perturbation :math:`hv` is ``FD_RELATIVE_STEP`` times :math:`|x|`."""
        return FD_RELATIVE_STEP * max(float(np.linalg.norm(x)), self.x_ref) / float(
            np.linalg.norm(v))

    def fold_gradient(self, u, lam) -> np.ndarray:
        """:math:`[g_x, g_\\omega, g_p] = -w^T (\\partial J_x/\\partial z)\\, v` (all z).

        By a central difference of :math:`w^T J_z` along :math:`v` (module docstring).
        """
        v, w, _ = self.null_vectors(u, lam)
        x, omega = u[:-1], u[-1]
        hb = self.hb_at(lam)
        h = self.difference_step(x, v)

        def w_jz(xs):  # w^T [J_x, dR/domega, dR/dp] at xs
            ev = hb.evaluate(xs, omega, jacobian=True, parameter=self.name)
            return np.concatenate([ev.jac_x.T @ w, [ev.dr_domega @ w, ev.dr_dparam @ w]])

        return -(w_jz(x + h * v) - w_jz(x - h * v)) / (2.0 * h)

    def jacobian(self, u, lam):
        """:math:`([[J_x, R_\\omega], [g_x, g_\\omega]], [R_p; g_p])`; the g row is approximate."""
        ev = self._solve(u, lam)[0]
        dg = self.fold_gradient(u, lam)
        j_u = _augment(ev.jac_x, [ev.dr_domega], [dg[:-1]])
        return j_u, np.append(ev.dr_dparam, dg[-1])

    def refresh(self, u, lam) -> None:
        """Borders from the null vectors at ``(u, lam)``: :math:`b = w/|w|`, :math:`c = v/|v|`.

        At a point of the curve this only scales :math:`g` and its gradient by a
        positive factor, so tangents and determinant signs are unchanged.
        """
        v, w, _ = self.null_vectors(u, lam)
        self.set_borders(w, v)

    def state(self, u, lam):
        """``(x, omega, xi)`` of a point."""
        return u[:-1], float(u[-1]), 0.0

    def accepted(self, u, lam) -> None:
        """Called by the tracer for every recorded point: refresh the borders there."""
        self.refresh(u, lam)

    def resized(self, n_harmonics: int) -> FoldProblem:
        """The same fold problem with another harmonic count (borders zero-padded)."""
        n = self.hb.n_dof
        return FoldProblem(self.hb.resize(n_harmonics), self.name,
                           HarmonicBalance.pad(self.b, n, n_harmonics),
                           HarmonicBalance.pad(self.c, n, n_harmonics),
                           self.x_ref, self.omega_ref, self.p_ref)

    def convert(self, u, other: FoldProblem) -> np.ndarray:
        """Map ``[x, omega]`` (or a tangent without its last entry) to ``other``'s size."""
        return np.append(HarmonicBalance.pad(u[:-1], self.hb.n_dof, other.n_harmonics), u[-1])


class _Recorder:
    """Per accepted point: store the parameter value, report progress.

    (The borders are refreshed by the problem's ``accepted``, which the tracer calls.)
    """

    def __init__(self, name: str, progress) -> None:
        self.name, self.progress = name, progress

    def __call__(self, i: int, point: Point) -> None:
        point.data[self.name] = float(point.lam)
        if self.progress is not None:
            self.progress(i, point)


def _checked_bounds(sysm: System, parameter: str, bounds, direction):
    """``(lo, hi, p0)``: the parameter's range, which contains its value at the fold."""
    sysm.require_continuable(parameter)
    par = sysm.parameter(parameter)
    lo, hi = sorted(par.validate(v) for v in check_range(parameter, bounds))
    p0 = float(sysm.p[parameter])
    if not lo <= p0 <= hi:
        raise ParameterError(f"bounds of {parameter} must contain its value at the starting "
                             f"fold, {parameter} = {p0:g}; got {lo:g}:{hi:g}")
    if isinstance(direction, (bool, np.bool_)) or not isinstance(
            direction, (int, float, np.integer, np.floating)) or direction not in (1, -1):
        raise ParameterError(f"direction must be +1 or -1, got {show(direction)}")
    return lo, hi, p0


def _at_count(hb: HarmonicBalance, point: Point, control):
    """``(hb, x, tangent_x, control)`` of the starting fold at the control's first count.

    An adaptive count starts from the fold's own; the fold and its tangent are padded or
    truncated to it.
    """
    x, tangent_x = point.u, point.tangent[:-1]
    if control.adaptive:  # from the starting fold's own count on
        control = dataclasses.replace(control, h_start=min(max(hb.n_harmonics, control.h_min),
                                                           control.h_max))
    if control.h_start != hb.n_harmonics:
        x = HarmonicBalance.pad(x, hb.n_dof, control.h_start)
        tangent_x = HarmonicBalance.pad(tangent_x, hb.n_dof, control.h_start)
        hb = hb.resize(control.h_start)
    return hb, x, tangent_x, control


@threads.managed
def _check_options(start, at, system, harmonics, h_range, h_max, **common) -> None:
    """The arguments of :func:`fold_continuation` checked alone, and their combinations."""
    check_arguments(**common)
    if system is not None:
        check_arguments(system=system)
    if harmonics is not None:
        check_arguments(harmonics=harmonics)
    check_arguments(h_range=h_range)
    refuse_unused_harmonic_options(harmonics, h_range, h_max)  # None: the start's count
    if isinstance(start, Point) and at is not None:
        raise ParameterError("at selects a point of a branch start; with a Point start it "
                             "would have no effect")
    if isinstance(start, Branch) and system is not None:
        raise ParameterError("system applies to a Point start only; a branch start carries "
                             "its model (it would have no effect)")


def fold_continuation(
    start: Branch | Point,
    parameter: str,
    bounds: tuple[float, float],
    *,
    at: str | int | None = None,
    system: System | None = None,
    harmonics="auto",
    tol: float | None = None,
    eps2: float | None = None,
    h_range: tuple[int, int] | None = None,
    h_max: int | None = None,
    max_seconds: float | None = None,
    frequency: tuple[float, float] | None = None,
    bothside: bool = True,
    direction: float = 1.0,
    step: StepOptions | None = None,
    newton: NewtonOptions | None = None,
    max_points: int | None = None,
    report_at=(),
    progress=None,
    name: str | None = None,
) -> Branch:
    """Continue a fold of a forced response in the system parameter ``parameter``.

    Parameters
    ----------
    start
        A branch of :func:`~contband.analyses.response.forced_response` computed in
        this session, or a fold :class:`Point` of one (then ``system`` is required).
    parameter
        Continuable parameter of the system (``system.continuable``), e.g. ``"force"``.
    bounds
        ``(p_min, p_max)``; must contain the parameter's value at the start. The curve
        ends where it leaves this range (``"EP"``).
    at
        Which point of a branch ``start`` to begin with: ``"LP1"``, ``"LP2"``, ... (the
        n-th fold, default the first) or an index into ``start.points``; refused with a
        :class:`Point` start (it is the point).
    system
        The forced system, only when ``start`` is a :class:`Point` (a branch carries
        its own: refused with one).
    harmonics
        ``"auto"`` (default): the count starts at that of the starting point and is
        adapted within ``h_range`` to keep the error estimate below ``tol`` (the accuracy
        contract of every analysis); an integer fixes it (padding or truncating the
        start, which the first correction converges); ``None`` fixes the starting
        point's count. A fixed count without ``tol`` records the error estimate at every
        10th and every labelled point.
    tol, eps2, h_range, h_max, max_seconds
        Accuracy and budgets, as for :func:`~contband.analyses.response.forced_response`.
    frequency
        Optional ``(omega_min, omega_max)``: also end where the fold frequency leaves
        this range. Without it the curve ends if :math:`\\omega` reaches 0.
    bothside
        Trace both directions from the start and join them (ordered by increasing
        ``direction``); otherwise only along ``direction``.
    direction
        ``+1`` or ``-1``: sign of the initial change of the parameter.
    report_at
        Parameter values at which points are located exactly and labelled ``"UZ"``
        (every crossing: both folds of a multivalued response).

    Returns
    -------
    Branch
        Points with ``u = [x, omega]`` and ``lam`` the parameter; ``point.data`` holds
        ``omega``, ``frequency``, ``amplitude``, ... as for
        :func:`~contband.analyses.response.forced_response`, and the parameter under its
        own name. Cusps are labelled ``"CP"``, other turning points of the curve in the
        parameter ``"LP"`` (see :func:`cusp_event`), branch points of the curve ``"BP"``.
        ``branch.settings["counters"]`` sums the work of both sides.

    Raises
    ------
    ParameterError
        (a ``ValueError``) for a parameter that cannot be continued, a label that is
        not on the branch, bounds that do not contain the start, or a start that is not
        a forced response.
    """
    _check_options(start, at, system, harmonics, h_range, h_max, step=step, newton=newton,
                   max_points=max_points, progress=progress)
    if name is not None:
        text("name", name)
    bothside = flag("bothside", bothside)
    report_at = numbers_list("report_at", report_at)
    text("parameter", parameter)
    hb, point, x_ref, omega_ref = fold_start(start, "LP1" if at is None else at, system)
    lo, hi, p0 = _checked_bounds(hb.system, parameter, bounds, direction)
    omega = float(point.lam)
    control, max_seconds = controlled(hb.n_harmonics if harmonics is None else harmonics,
                                      eps2, h_range, tol, h_max, max_seconds)
    hb, x, tangent_x, control = _at_count(hb, point, control)
    u0 = np.append(x, omega)

    # initial borders: at a fold the tangent of the response is the right null vector,
    # and dR/domega lies outside the range of J_x (else it would be a branch point)
    ev = hb.evaluate(x, omega, jacobian=True)
    if not np.linalg.norm(tangent_x) > 0:
        tangent_x = np.ones_like(x)

    def make_problem() -> FoldProblem:
        prob = FoldProblem(hb, parameter, ev.dr_domega, tangent_x, x_ref, omega_ref, hi - lo)
        prob.refresh(u0, p0)  # one refinement: borders from the null vectors
        return prob

    if frequency is not None:
        frequency = check_range("frequency", frequency, positive=True)
    events = fold_curve_events(lo, hi, frequency, report_at)
    step = resolve_step(step, max_points, "fold")
    label = name or f"fold_{parameter}"
    sides = [d for d in ((-direction, direction) if bothside else (direction,))
             if not (d > 0 and p0 == hi or d < 0 and p0 == lo)]  # no room beyond a bound
    parts = []
    for k, d in enumerate(sides):
        # max_points counts the joined curve: the two sides share their start point
        side = step if len(sides) == 1 else dataclasses.replace(
            step, max_points=(step.max_points + 2 - k) // 2)
        cont = PseudoArclength(step=side, newton=newton,
                               events=[cusp_event(1.0 / omega_ref), branch_point_event()])
        prob = make_problem()
        parts.append(trace(prob, u0, p0, control=control, continuer=cont, events=events,
                           direction=d, progress=_Recorder(parameter, progress), name=label,
                           limits=Limits(max_seconds=max_seconds)))
    branch = parts[0] if len(parts) == 1 else join(parts[0], parts[1])
    branch.settings.update(
        analysis="fold", parameter=parameter, bounds=(lo, hi),
        started_from=getattr(start, "name", "point"), start=dict(omega=omega, value=p0),
        fd_relative_step=FD_RELATIVE_STEP, **control_settings(control),
        harmonics="auto" if control.adaptive else control.h_start)
    return branch
