r"""A system seen at a subharmonic base frequency (for period-doubled and other subharmonic motion).

Harmonic balance represents motions of period :math:`2\pi/\omega`. A period-:math:`m`
subharmonic motion of a system forced at :math:`\omega` has base frequency
:math:`\Omega = \omega/m`; in harmonics of :math:`\Omega` the force sits at harmonic
:math:`m`. :class:`Subharmonic` wraps a system so that its excitation harmonics are
multiplied by :math:`m`; everything else is the wrapped system's. A period-:math:`T`
solution embeds exactly (harmonic :math:`k` becomes :math:`mk`), so a period-doubling
point of the original branch is a branch point of the embedded one.
"""

from __future__ import annotations

from typing import Any, final

from contband._core import checks
from contband.systems._base import Excitation, LinearDerivative, System

#: Largest period ratio ``m`` (the force then sits at harmonic ``m``, which the harmonic
#: count must reach: 64 is the command line's largest count).
MAX_RATIO = 64


@final
class Subharmonic(System):
    """``system`` with its excitation at ``ratio`` times the harmonic index.

    ``ratio`` (the period ratio :math:`m`) is an integer from 1 to :data:`MAX_RATIO`.
    """

    def __init__(self, system: System, ratio: int = 2) -> None:
        checks.instance("system", system, System, "a contband System")
        self.inner = system
        self.ratio = checks.integer("ratio", ratio, 1, MAX_RATIO)
        self.name = f"{system.name}/{self.ratio}"
        self.parameters = system.parameters
        self.continuable = system.continuable
        self.nonlinearity_degree = system.nonlinearity_degree
        self._p = system.p

    def __reduce__(self):
        return (Subharmonic, (self.inner, self.ratio))

    def parameter(self, name: str):  # type: ignore[override]
        """As the wrapped system."""
        return self.inner.parameter(name)

    def require_continuable(self, name: str) -> None:
        """As the wrapped system."""
        self.inner.require_continuable(name)

    def with_params(self, **changes: Any) -> Subharmonic:
        """The wrapped system with changed parameters, wrapped again."""
        return Subharmonic(self.inner.with_params(**changes), self.ratio)

    def _scale(self, exc) -> tuple[Excitation, ...]:
        return tuple(Excitation(e.harmonic * self.ratio, e.cos, e.sin) for e in exc)

    @property
    def n_dof(self) -> int:
        """As the wrapped system."""
        return self.inner.n_dof

    def mass(self):
        """As the wrapped system."""
        return self.inner.mass()

    def damping(self):
        """As the wrapped system."""
        return self.inner.damping()

    def stiffness(self):
        """As the wrapped system."""
        return self.inner.stiffness()

    def epmc_matrix(self):
        """As the wrapped system."""
        return self.inner.epmc_matrix()

    @property
    def tangent_pattern(self):
        """As the wrapped system."""
        return self.inner.tangent_pattern

    @property
    def is_nonlinear(self) -> bool:
        """As the wrapped system."""
        return self.inner.is_nonlinear

    def nonlinear_force(self, q, qd):
        """As the wrapped system."""
        return self.inner.nonlinear_force(q, qd)

    def nonlinear_tangent(self, q, qd):
        """As the wrapped system."""
        return self.inner.nonlinear_tangent(q, qd)

    def nonlinear_force_derivative(self, name, q, qd):
        """As the wrapped system."""
        return self.inner.nonlinear_force_derivative(name, q, qd)

    def excitation(self) -> tuple[Excitation, ...]:
        """The wrapped excitation at ``ratio`` times its harmonic index."""
        return self._scale(self.inner.excitation())

    def linear_derivative(self, name: str) -> LinearDerivative:
        """As the wrapped system, with the excitation derivative re-indexed."""
        d = self.inner.linear_derivative(name)
        dmxi = d.dMxi
        if dmxi is None and type(self.inner).epmc_matrix is System.epmc_matrix:
            dmxi = d.dM
        return LinearDerivative(d.dM, d.dC, d.dK, self._scale(d.dexcitation), dMxi=dmxi)

    @property
    def has_harmonic_operator(self) -> bool:
        """As the wrapped system."""
        return self.inner.has_harmonic_operator

    def harmonic_operator(self, k: int, omega: float):
        """As the wrapped system: its operators depend on the frequency :math:`k\\Omega` only."""
        return self.inner.harmonic_operator(k, omega)

    def harmonic_operator_derivative(self, name: str, k: int, omega: float):
        """As the wrapped system."""
        return self.inner.harmonic_operator_derivative(name, k, omega)

    def linear_dofs(self):
        """As the wrapped system."""
        return self.inner.linear_dofs()

    def amplitude_dof(self) -> int:
        """As the wrapped system."""
        return self.inner.amplitude_dof()

    def span_dofs(self):
        """As the wrapped system."""
        return self.inner.span_dofs()

    def dof_scale(self):
        """As the wrapped system."""
        return self.inner.dof_scale()

    def amplitude_scale(self) -> float:
        """As the wrapped system."""
        return self.inner.amplitude_scale()

    def frequency_scale(self) -> float:
        """As the wrapped system."""
        return self.inner.frequency_scale()

    def analysis_memory(self, n_harmonics: int):
        """As the wrapped system (the HB size is the same at the subharmonic base)."""
        return self.inner.analysis_memory(n_harmonics)

    def metadata(self) -> dict[str, Any]:
        """The wrapped system's metadata and the ratio."""
        md = self.inner.metadata()
        md["subharmonic_ratio"] = self.ratio
        return md

