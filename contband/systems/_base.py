"""The :class:`System` contract: a mechanical model in second-order form.

A system is the semi-discrete equation of motion ([KL09] Eq. 10, structural part)

.. math::

    M \\ddot q + C \\dot q + K q + f_{nl}(q, \\dot q) = f_{ext}(t),

with constant matrices :math:`M`, :math:`C` (damping *and* the skew gyroscopic matrix
of a moving continuum) and :math:`K`, a nonlinear force evaluated pointwise in time, and
harmonic excitation. It knows nothing about harmonics or continuation: the
discretization (:mod:`contband.discretizations`) turns it into a residual.
"""

from __future__ import annotations

import math
import numbers
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from contband._core.checks import integer, show
from contband._core.errors import ParameterError
from contband._core.resources import require_memory
from contband.systems.modal import ComplexFrequencyWarning, quadratic_modes


@dataclass(frozen=True)
class Parameter:
    """A named, validated model parameter.

    Parameters
    ----------
    name
        Identifier used by ``--set NAME=VALUE`` and ``System(name=value)``.
    default
        Value used when the user gives none.
    unit
        Physical unit, for archives and plots (``"-"`` for non-dimensional).
    doc
        One-line description.
    lower, upper
        Allowed closed range for numbers; ``open_lower`` / ``open_upper`` exclude the ends.
    kind
        ``"float"``, ``"int"`` or ``"choice"``.
    choices
        Allowed values when ``kind == "choice"``.
    """

    name: str
    default: Any
    unit: str = "-"
    doc: str = ""
    lower: float = -math.inf
    upper: float = math.inf
    open_lower: bool = False
    open_upper: bool = False
    kind: str = "float"
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ParameterError(f"a Parameter name must be an identifier, got {self.name!r}")
        if self.kind not in ("float", "int", "choice"):
            raise ParameterError(f"Parameter {self.name}: kind must be 'float', 'int' or "
                                 f"'choice', got {self.kind!r}")
        if self.kind == "choice":
            if not self.choices or not all(isinstance(c, str) for c in self.choices):
                raise ParameterError(f"Parameter {self.name}: a choice needs choices, a "
                                     f"tuple of strings, got {self.choices!r}")
            return
        bounds = (self.lower, self.upper)
        if any(isinstance(b, bool) or not isinstance(b, (int, float)) or math.isnan(b)
               for b in bounds) or self.lower > self.upper:
            raise ParameterError(f"Parameter {self.name}: lower and upper must be numbers with "
                                 f"lower <= upper, got {self.lower!r}, {self.upper!r}")

    def describe_range(self) -> str:
        """Human-readable allowed range, e.g. ``"0 <= velocity < inf"``."""
        if self.kind == "choice":
            return f"{self.name} in {{{', '.join(self.choices)}}}"
        lo = "<" if self.open_lower else "<="
        hi = "<" if self.open_upper else "<="
        return f"{_fmt(self.lower)} {lo} {self.name} {hi} {_fmt(self.upper)}"

    def validate(self, value: Any) -> Any:
        """``value`` checked against the kind and range (a number, or a choice's string).

        Only a real number is a number here (a bool, a string, a complex number, an array
        of more than one entry, NaN or inf are refused): ``Duffing(k3="1")`` is an error
        in the API. Text is converted by :meth:`parse` (``--set NAME=VALUE``).
        """
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(f"invalid {self.describe_range()}, got {value!r}")
            return str(value)
        kind = "an integer" if self.kind == "int" else "a number"
        what = f"{self.name} must be {kind} ({self.describe_range()}), got {show(value)}"
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            # float(True) == 1.0 and float("1") == 1.0 would accept a flag or text
            raise ParameterError(what)
        if self.kind == "int" and isinstance(value, (int, np.integer)):
            v: float | int = int(value)  # exact, also beyond the range of a float
        else:
            try:
                v = float(value)
            except (ValueError, OverflowError):
                raise ParameterError(what) from None
            if self.kind == "int":
                if not (math.isfinite(v) and v.is_integer()):
                    raise ParameterError(what)
                v = int(v)
        if not math.isfinite(v):
            raise ParameterError(what.replace(" a number", " a finite number"))
        ok_lo = v > self.lower if self.open_lower else v >= self.lower
        ok_hi = v < self.upper if self.open_upper else v <= self.upper
        if not (ok_lo and ok_hi):
            raise ParameterError(
                f"{self.name} = {show(value)} is outside the allowed range "
                f"{self.describe_range()}")
        return v

    def parse(self, text: str) -> Any:
        """``text`` (``--set NAME=VALUE``) converted to the parameter's kind, then validated."""
        if self.kind == "choice" or not isinstance(text, str):
            return self.validate(text)
        try:
            value: Any = float(text)
        except ValueError:
            kind = "an integer" if self.kind == "int" else "a number"
            raise ParameterError(f"{self.name} must be {kind} ({self.describe_range()}), "
                                 f"got {text!r}") from None
        if self.kind == "int" and re.fullmatch(r"\s*[+-]?\d+\s*", text):
            value = int(text)  # exact
        return self.validate(value)


def _rebuild(cls, parameters: dict[str, Any]):
    """Unpickle a :class:`System` from its class and parameters."""
    return cls(**parameters)


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


@dataclass(frozen=True)
class Excitation:
    """Harmonic force :math:`f_c \\cos(k\\tau) + f_s \\sin(k\\tau)`, :math:`\\tau = \\omega t`.

    Parameters
    ----------
    harmonic
        Harmonic index ``k >= 0`` of the force (``0`` = static load).
    cos, sin
        Force amplitude vectors, shape ``(n_dof,)``.
    """

    harmonic: int
    cos: np.ndarray
    sin: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.sin is None:
            object.__setattr__(self, "sin", np.zeros_like(self.cos))


@dataclass(frozen=True)
class LinearDerivative:
    """Exact derivatives of a system's constant terms with respect to one parameter.

    ``None`` means the term does not depend on the parameter.
    """

    dM: np.ndarray | None = None
    dC: np.ndarray | None = None
    dK: np.ndarray | None = None
    dexcitation: tuple[Excitation, ...] = ()
    #: Derivative of :meth:`System.epmc_matrix`; ``None`` means ``dM`` for systems whose
    #: EPMC matrix is their mass matrix (the default), else zero.
    dMxi: np.ndarray | None = None


class System(ABC):
    """Abstract mechanical system :math:`M\\ddot q + C\\dot q + Kq + f_{nl}(q,\\dot q) = f_{ext}`.

    To implement a new system:

    1. Declare ``name`` (used by the CLI) and ``parameters``, a tuple of
       :class:`Parameter`; they are validated on construction and available as
       ``self.p[name]``.
    2. Implement :attr:`n_dof`, :meth:`mass`, :meth:`damping`, :meth:`stiffness`.
       ``damping`` holds *every* term proportional to velocity, including the skew
       gyroscopic matrix of axially moving continua.
    3. If the system is nonlinear, override :meth:`nonlinear_force` and
       :meth:`nonlinear_tangent`. Both are evaluated for all time samples at once:
       ``q`` and ``qd`` have shape ``(n_time, n_dof)``. The tangent is returned as
       values on the sparsity pattern :attr:`tangent_pattern` (default: dense).
    4. Override :meth:`excitation` for forced problems.
    5. To make a parameter available for continuation, list it in ``continuable``
       and implement :meth:`linear_derivative` (and :meth:`nonlinear_force_derivative`
       if :math:`f_{nl}` depends on it). Derivatives must be exact: the tests compare
       them with finite differences.
    6. Optionally override :meth:`harmonic_operator` to add a linear,
       frequency-dependent dynamic stiffness per harmonic (e.g. a condensed fluid).
    7. Optionally override :meth:`amplitude_dof` (reference DOF for amplitude and
       phase conditions) and :meth:`metadata`.

    Systems are immutable: :meth:`with_params` returns a modified copy.
    """

    name: ClassVar[str] = "system"
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    continuable: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **values: Any) -> None:
        known = {p.name: p for p in self.parameters}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ParameterError(
                f"unknown parameter(s) {', '.join(unknown)} for model '{self.name}'; "
                f"valid names: {', '.join(known) or '(none)'}"
            )
        p = {n: par.validate(values.get(n, par.default)) for n, par in known.items()}
        self._p: Mapping[str, Any] = MappingProxyType(p)
        self._check()
        # before the subclass allocates anything: refuse a model that cannot fit
        need, detail = self.memory_estimate()
        require_memory(need, f"model '{self.name}' ({detail})" if detail
                       else f"model '{self.name}'")

    # -- parameters -----------------------------------------------------------------
    @property
    def p(self) -> Mapping[str, Any]:
        """Read-only mapping of the validated parameter values."""
        return self._p

    def with_params(self, **changes: Any) -> System:
        """Return a copy with some parameters changed (validated again)."""
        return type(self)(**{**dict(self._p), **changes})

    def __reduce__(self):
        # pickled as class + parameters (rebuilt on the other side): parallel workers
        return (_rebuild, (type(self), dict(self._p)))

    def _check(self) -> None:  # noqa: B027 - optional hook, empty by design
        """Hook for cross-parameter validation; raise :class:`ParameterError`."""

    def memory_estimate(self) -> tuple[float, str]:
        """Estimated peak memory (bytes) of building the model, and what dominates it.

        :class:`System` calls it on construction, *before* the subclass allocates
        anything, and refuses the model with a
        :class:`~contband._core.errors.ResourceError` if it exceeds the memory available
        (:mod:`contband._core.resources`); an override may therefore read ``self.p``
        only. The default (small models) is ``(0, "")``.
        """
        return 0.0, ""

    def analysis_memory(self, n_harmonics: int) -> tuple[float, str]:
        """Estimated peak memory (bytes) of a harmonic-balance analysis with ``n_harmonics``.

        The default counts the HB Jacobian and its LU factors (measured: about 150
        bytes per nonzero of the sparse Jacobian with SuperLU, five dense copies of a
        dense one) and the dense companion eigenproblem of the linear start
        (:func:`~contband.systems.modal.quadratic_modes`, ``2 n`` square, complex).
        Models with other costs (a condensed fluid) override it. The analyses call it
        before computing (:func:`contband.analyses._common.check_memory`).
        """
        n = self.n_dof
        r = 2 * int(n_harmonics) + 1
        dense = n <= 40 and not any(hasattr(a, "nnz") for a in (self.mass(), self.stiffness()))
        if dense:
            jac = 5 * 8.0 * (r * n) ** 2
        else:
            nnz_t = len(self.tangent_pattern[0])
            nnz_lin = max(nnz_t, 3 * n)
            jac = 150.0 * (r * r * nnz_t + r * nnz_lin)
        eig = 6 * 8.0 * (2 * n) ** 2
        return jac + eig, f"{n} DOFs, {n_harmonics} harmonics"

    @classmethod
    def parameter(cls, name: str) -> Parameter:
        """The :class:`Parameter` called ``name``."""
        for par in cls.parameters:
            if par.name == name:
                return par
        raise ParameterError(
            f"unknown parameter {name!r} for model '{cls.name}'; valid names: "
            f"{', '.join(p.name for p in cls.parameters)}"
        )

    def require_continuable(self, name: str) -> None:
        """Raise a :class:`ParameterError` unless ``name`` can be continued."""
        self.parameter(name)
        if name not in self.continuable:
            raise ParameterError(
                f"parameter {name!r} of model '{self.name}' cannot be a continuation "
                f"parameter; continuable: {', '.join(self.continuable) or '(none)'}"
            )

    # -- linear part ----------------------------------------------------------------
    @property
    @abstractmethod
    def n_dof(self) -> int:
        """Number of degrees of freedom ``n``."""

    @abstractmethod
    def mass(self) -> np.ndarray:
        """Mass matrix :math:`M`, shape ``(n, n)``."""

    @abstractmethod
    def damping(self) -> np.ndarray:
        """Velocity matrix :math:`C` (damping plus gyroscopic), shape ``(n, n)``."""

    @abstractmethod
    def stiffness(self) -> np.ndarray:
        """Linear stiffness :math:`K` (tangent at :math:`q = 0`), shape ``(n, n)``."""

    # -- nonlinear part -------------------------------------------------------------
    @property
    def is_nonlinear(self) -> bool:
        """False if :meth:`nonlinear_force` is identically zero."""
        return type(self).nonlinear_force is not System.nonlinear_force

    #: Polynomial degree of :math:`f_{nl}` in :math:`(q, \\dot q)`; it sets the alias-free
    #: AFT sample count (use a generous value for non-polynomial forces).
    nonlinearity_degree: ClassVar[int] = 3

    @property
    def tangent_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices of the nonzeros of :math:`\\partial f_{nl}/\\partial q`.

        The same pattern is used for :math:`\\partial f_{nl}/\\partial \\dot q`.
        """
        n = self.n_dof
        r, c = np.divmod(np.arange(n * n), n)
        return r, c

    def nonlinear_force(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Nonlinear force :math:`f_{nl}`, vectorised over time samples.

        Parameters
        ----------
        q, qd
            Displacements and velocities, shape ``(n_time, n_dof)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(n_time, n_dof)``.
        """
        return np.zeros_like(q)

    def nonlinear_tangent(
        self, q: np.ndarray, qd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Tangents :math:`\\partial f_{nl}/\\partial q`, :math:`\\partial f_{nl}/\\partial\\dot q`.

        Returns
        -------
        dfdq : numpy.ndarray
            Values on :attr:`tangent_pattern`, shape ``(n_time, nnz)``.
        dfdqd : numpy.ndarray or None
            Same layout, or ``None`` when :math:`f_{nl}` does not depend on :math:`\\dot q`.
        """
        return np.zeros((q.shape[0], len(self.tangent_pattern[0]))), None

    # -- forcing ----------------------------------------------------------------------
    def excitation(self) -> tuple[Excitation, ...]:
        """Harmonic external forces (empty for free vibration)."""
        return ()

    # -- parameter derivatives --------------------------------------------------------
    def linear_derivative(self, name: str) -> LinearDerivative:
        """Exact derivatives of :math:`M, C, K, f_{ext}` with respect to parameter ``name``."""
        self.require_continuable(name)
        raise NotImplementedError(f"{type(self).__name__}.linear_derivative({name!r})")

    def nonlinear_force_derivative(
        self, name: str, q: np.ndarray, qd: np.ndarray
    ) -> np.ndarray | None:
        """:math:`\\partial f_{nl}/\\partial p` for samples ``q, qd``; ``None`` if independent."""
        return None

    # -- hooks --------------------------------------------------------------------------
    def harmonic_operator(
        self, k: int, omega: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Extra linear dynamic stiffness of harmonic ``k`` at base frequency ``omega``.

        For a linear subsystem condensed onto the DOFs (e.g. the fluid of [KL09]
        §3.1), return the complex matrix :math:`Z_k(\\omega)` acting on the complex
        harmonic amplitude :math:`\\hat q_k = a_k - i b_k` and its derivative
        :math:`\\partial Z_k/\\partial\\omega`. ``None`` (the default) means no such term.
        """
        return None

    def harmonic_operator_derivative(self, name: str, k: int, omega: float):
        """:math:`\\partial Z_k/\\partial p` for parameter ``name`` (``None``: independent)."""
        return None

    def epmc_matrix(self):
        """Matrix :math:`M_\\xi` of the EPMC term :math:`-\\xi M_\\xi \\dot q` (default :math:`M`).

        Systems with auxiliary (non-structural) DOFs, such as fluid pressures, return
        the structural mass only, so that the artificial damping acts on the structure.
        """
        return self.mass()

    def linear_mode(self, mode: int):
        """Frequency and complex shape of linear mode ``mode`` (1-based) for backbone starts.

        Returns ``(omega, phi)`` with :math:`q = \\mathrm{Re}(\\varphi e^{i\\omega t})`.
        The default solves the gyroscopic eigenproblem of :math:`M, C, K`; systems with a
        :meth:`harmonic_operator` override it (nonlinear eigenproblem).
        """
        import warnings

        mode = integer("mode", mode, 1)
        with warnings.catch_warnings():
            # the unstable eigenvalues are reported below if they leave too few modes
            warnings.simplefilter("ignore", ComplexFrequencyWarning)
            modes = quadratic_modes(self.mass(), self.damping(), self.stiffness(), mode,
                                    grid_scale=getattr(self, "grid_scale_fraction", None))
        n = len(modes.omega)
        if n < mode:
            why = (f"; {modes.unstable.size} eigenvalue(s) are real or growing (zero or "
                   "negative stiffness, divergence or flutter)" if modes.unstable.size else "")
            if n == 0:
                why = why or "; its linear eigenvalues are zero (no linear stiffness)"
                raise ParameterError(
                    f"model '{self.name}' has no oscillating linear mode to start from{why}")
            raise ParameterError(f"mode must be between 1 and {n} for model '{self.name}' "
                                 f"({n} oscillating linear mode(s){why}), got {mode}")
        return float(modes.omega[mode - 1]), modes.shapes[:, mode - 1]

    @property
    def has_harmonic_operator(self) -> bool:
        """True if :meth:`harmonic_operator` is overridden."""
        return type(self).harmonic_operator is not System.harmonic_operator

    def amplitude_dof(self) -> int:
        """Reference DOF for amplitude and phase conditions (default: the first)."""
        return 0

    def linear_dofs(self) -> np.ndarray | list[np.ndarray] | None:
        """DOFs whose equations are linear and time-invariant (e.g. fluid pressures), or None.

        An index array, or a list of groups with no linear coupling between them. No
        nonlinear force may act on their rows or columns, and no harmonic operator
        beyond the static one may couple them. The solvers then eliminate them harmonic
        by harmonic and group by group (:class:`~contband._core.linalg.BlockSchur`),
        which is exact. :meth:`~contband.discretizations.harmonic_balance.HarmonicBalance.epsilon2`
        then measures the other DOFs only (the linear ones are eliminated), as a condensed
        model of the same system would.
        """
        return None

    def span_dofs(self) -> np.ndarray | None:
        """DOFs over which the alternative "maximum over the span" amplitude is taken."""
        return None

    def dof_scale(self) -> np.ndarray:
        """Typical magnitude of each DOF per unit structural displacement (default ones).

        Continuation weights the unknowns by its inverse, so that DOFs of other units
        (e.g. fluid pressures in Pa) do not dominate the arclength norm.
        """
        return np.ones(self.n_dof)

    def amplitude_scale(self) -> float:
        """Length that makes amplitudes non-dimensional (the span L for strings; default 1)."""
        return 1.0

    def frequency_scale(self) -> float:
        """Angular frequency that makes frequencies non-dimensional (default 1).

        For the string models this is :math:`\\omega_{l0} = \\pi c/L`, so that
        :math:`F = \\omega/\\omega_{l0} = f\\,2L\\sqrt{m/T_0}` ([KL09] Eq. 25).
        """
        return 1.0

    def metadata(self) -> dict[str, Any]:
        """Model name and parameters, for archives."""
        units = {p.name: p.unit for p in self.parameters}
        return {"model": self.name, "class": type(self).__name__,
                "parameters": dict(self._p), "units": units, "n_dof": self.n_dof}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._p.items())
        return f"{type(self).__name__}({args})"
