"""The 20-DOF cubic chain (benchmark B3), written as a user would: a subclass of ``System``.

``n`` unit masses between two walls joined by ``n + 1`` springs, each with the force
:math:`k e + k_3 e^3` on its elongation :math:`e`, 1 % modal damping on every linear mode,
and the force :math:`F\\cos\\Omega t` on the first mass. The forced response of the first
mode is traced over :math:`\\Omega` = 0.12 ... 0.18 (:math:`\\omega_1 = 2\\sin(\\pi/42)`
= 0.14946). Used by ``tests/test_chain.py`` and ``bench_accuracy.py``.
"""

from __future__ import annotations

import numpy as np

from contband import Excitation, LinearDerivative, Parameter, System


class Chain(System):
    """Fixed-fixed chain of unit masses with cubic springs and modal damping."""

    name = "chain"
    parameters = (
        Parameter("n", 20, "-", "number of masses", lower=1, kind="int"),
        Parameter("k", 1.0, "N/m", "linear stiffness of every spring", lower=0.0,
                  open_lower=True),
        Parameter("k3", 0.5, "N/m^3", "cubic stiffness of every spring"),
        Parameter("zeta", 0.01, "-", "modal damping ratio of every mode", lower=0.0),
        Parameter("damping", "modal", "-", "modal: zeta on every mode (dense C); stiffness: "
                  "C proportional to K with zeta on mode 1 (tridiagonal C)", kind="choice",
                  choices=("modal", "stiffness")),
        Parameter("force", 0.1, "N", "amplitude F of F cos(Omega t) on mass 1"),
    )
    continuable = ("force",)

    def __init__(self, **values) -> None:
        super().__init__(**values)
        n = self.p["n"]
        # elongations e = D q of the n + 1 springs (the walls do not move)
        self._d = np.eye(n + 1, n) - np.eye(n + 1, n, -1)
        self._k = self.p["k"] * self._d.T @ self._d
        lam, phi = np.linalg.eigh(self._k)  # unit masses: M = I, mass-normalised modes
        if self.p["damping"] == "modal":
            self._c = phi @ np.diag(2.0 * self.p["zeta"] * np.sqrt(lam)) @ phi.T
        else:
            self._c = 2.0 * self.p["zeta"] / np.sqrt(lam[0]) * self._k

    @property
    def n_dof(self) -> int:
        """One DOF per mass."""
        return self.p["n"]

    def mass(self) -> np.ndarray:
        """Unit masses."""
        return np.eye(self.n_dof)

    def damping(self) -> np.ndarray:
        """Modal: :math:`C = 2\\zeta\\sqrt{K}` (dense); stiffness: :math:`(2\\zeta/\\omega_1)K`."""
        return self._c

    def stiffness(self) -> np.ndarray:
        """:math:`k D^T D`, tridiagonal."""
        return self._k

    def nonlinear_force(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """:math:`D^T k_3 e^3` with :math:`e = Dq` for every time sample."""
        e = q @ self._d.T
        return (self.p["k3"] * e**3) @ self._d

    @property
    def tangent_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Tridiagonal: a spring couples its two masses."""
        n = self.n_dof
        i = np.arange(n)
        rows = np.concatenate([i, i[1:], i[:-1]])
        cols = np.concatenate([i, i[:-1], i[1:]])
        return rows, cols

    def nonlinear_tangent(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, None]:
        """:math:`D^T \\mathrm{diag}(3k_3e^2) D` on the tridiagonal pattern."""
        s = 3.0 * self.p["k3"] * (q @ self._d.T) ** 2  # (n_time, n + 1) spring tangents
        diag = s[:, :-1] + s[:, 1:]  # springs left and right of each mass
        off = -s[:, 1:-1]  # the spring between masses i and i + 1
        return np.concatenate([diag, off, off], axis=1), None

    def excitation(self) -> tuple[Excitation, ...]:
        """:math:`F\\cos\\Omega t` on the first mass."""
        if self.p["force"] == 0.0:
            return ()
        f = np.zeros(self.n_dof)
        f[0] = self.p["force"]
        return (Excitation(1, f),)

    def linear_derivative(self, name: str) -> LinearDerivative:
        """Only the force is continuable: it enters the excitation linearly."""
        self.require_continuable(name)
        f = np.zeros(self.n_dof)
        f[0] = 1.0
        return LinearDerivative(dexcitation=(Excitation(1, f),))


#: The benchmark's frequency range.
FREQUENCY = (0.12, 0.18)
