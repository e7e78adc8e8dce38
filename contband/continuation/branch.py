r"""Results of a continuation run: points, labelled special points, and why it ended.

One way to read a branch, in memory (:class:`Branch`) and read back from an archive
(:class:`contband.io.tables.BranchTable`, what :func:`contband.load` returns): both have

* ``len(branch)``, ``branch.points`` (a list of :class:`Point`), ``branch.labels``;
* ``branch.special(label)``: ``[(i, Point)]`` of the labelled points;
* ``branch.column("x")`` and ``branch["x"]``: a result over all points (``amplitude``,
  ``omega``, ``harmonics``, ...) or a point field (``lam``, ``s``, ``ds``,
  ``iterations``, ``det_sign``, ``label``);
* ``point.coefficients``: the Fourier state, rows :math:`a_0, a_1, b_1, \ldots, a_H, b_H`
  and one column per DOF; ``branch.coefficients`` stacks them, zero-padded to the largest
  harmonic count; ``point.multipliers``: the Floquet multipliers when computed.

The time history of any DOF or linear output of a point is
:func:`contband.time_history` (``cb.time_history(branch.points[i], dof)``), its
amplitude over a branch :func:`contband.amplitude`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.errors import ParameterError
from contband._core.status import Status


class ColumnError(ParameterError, KeyError):
    """A branch has no column of the requested name (the message lists those it has).

    A :class:`~contband.ParameterError`, and a :class:`KeyError` as a missing key of an
    archived table always was.
    """

    __str__ = Exception.__str__  # the message, not KeyError's repr of it


#: The point fields a branch offers as columns, besides the results in ``point.data``.
FIELDS = ("lam", "s", "ds", "iterations", "det_sign", "label")


@dataclass
class Point:
    """One converged point of a branch.

    Attributes
    ----------
    u, lam
        Unknowns and parameter.
    tangent
        Unit tangent :math:`(\\dot u, \\dot\\lambda)` in the weighted norm, oriented along
        the direction of continuation.
    s
        Arclength from the start (weighted norm).
    iterations
        Newton iterations of the step: the corrector's, or for a chord corrector
        (:attr:`NewtonOptions.chord`) those full Newton would have taken (the count the
        step control uses).
    ds
        Step that led to this point.
    det_sign
        Sign of the determinant of the augmented Jacobian (branch-point test).
    label
        ``""`` for a regular point, else ``"LP"`` (fold), ``"BP"`` (branch point),
        ``"EP"`` (end point) or a user event name.
    data
        Per-point results added by the analysis (amplitude, harmonics, ...).
    """

    u: np.ndarray
    lam: float
    tangent: np.ndarray
    s: float = 0.0
    iterations: int = 0
    ds: float = 0.0
    det_sign: int = 0
    label: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def coefficients(self) -> np.ndarray | None:
        r"""The Fourier state ``(2H + 1, n_dof)``: rows :math:`a_0, a_1, b_1, \ldots`.

        :math:`q(\tau) = a_0 + \sum_k a_k\cos k\tau + b_k\sin k\tau`, :math:`\tau =
        \omega t`, as the analyses store it (``data["_x"]``); None if the point has none.
        """
        x = self.data.get("_x")
        return None if x is None else np.asarray(x)

    @property
    def multipliers(self) -> np.ndarray | None:
        """Floquet multipliers of the point, when the analysis computed them (else None)."""
        mu = self.data.get("_multipliers")
        return None if mu is None else np.asarray(mu)

    def __repr__(self) -> str:
        shown = {k: v for k, v in self.data.items()
                 if not k.startswith("_") and isinstance(v, (int, float))}
        info = ", ".join(f"{k}={v:.6g}" for k, v in list(shown.items())[:6])
        return (f"Point(label={self.label!r}, lam={self.lam:.10g}, n={self.u.size}, "
                f"iterations={self.iterations}{', ' + info if info else ''})")


@dataclass
class Branch:
    """A continued branch: its points in order, special points labelled among them."""

    points: list[Point] = field(default_factory=list)
    status: Status = Status.RUNNING
    name: str = "branch"
    settings: dict[str, Any] = field(default_factory=dict)
    #: Run-time objects needed to resume or switch branches (problem, options); not archived.
    context: dict[str, Any] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.points)

    @property
    def success(self) -> bool:
        """True when the requested range was covered."""
        return self.status.success

    @property
    def message(self) -> str:
        """Why the branch ended, in words (``settings["reason"]`` or a model's failure)."""
        if self.status is Status.MODEL_ERROR and self.settings.get("model_error"):
            return f"stopped: {self.settings['model_error']}"
        reason = self.settings.get("reason")
        return f"{self.status.value}: {reason}" if reason else self.status.value

    @property
    def lam(self) -> np.ndarray:
        """Continuation parameter of every point."""
        return np.array([p.lam for p in self.points])

    @property
    def labels(self) -> list[str]:
        """The label of every point (``""`` for a regular one)."""
        return [p.label for p in self.points]

    def column(self, key: str) -> np.ndarray:
        """Array of ``point.data[key]`` (or of the point field ``key``) over all points.

        Points that lack a key some other point has give NaN there (e.g. the stability
        columns of a backbone's exact linear limit). ``branch[key]`` is the same.

        Raises
        ------
        ColumnError
            If no point has ``key`` (an empty branch gives an empty array); a
            :class:`~contband.ParameterError` and a :class:`KeyError`.
        """
        if not isinstance(key, str):
            raise ParameterError(f"a column is named by a string (e.g. 'amplitude'), got "
                                 f"{type(key).__name__} {key!r}; the points are "
                                 "branch.points[i]")
        if not self.points:
            return np.array([])
        if key in FIELDS or key in ("u", "tangent"):
            return np.array([getattr(p, key) for p in self.points])
        if not any(key in p.data for p in self.points):
            known = sorted({k for p in self.points for k in p.data if not k.startswith("_")})
            raise ColumnError(f"branch '{self.name}' has no column {key!r}; its columns: "
                              f"{', '.join(known)}, and the point fields "
                              f"{', '.join(FIELDS)}")
        return np.array([p.data.get(key, np.nan) for p in self.points])

    def __getitem__(self, key: str) -> np.ndarray:
        """``branch["amplitude"]``: :meth:`column`."""
        return self.column(key)

    @property
    def coefficients(self) -> np.ndarray | None:
        """Every point's :attr:`Point.coefficients`, ``(n, 2 H_max + 1, n_dof)``, zero-padded.

        None if no point has them.
        """
        return stack([p.coefficients for p in self.points], 0.0)

    @property
    def multipliers(self) -> np.ndarray | None:
        """Every point's Floquet multipliers, NaN-padded; None if no point has them."""
        return stack([p.multipliers for p in self.points], np.nan, complex)

    @property
    def issues(self) -> list[dict]:
        """What the continuation's events could not do (``settings["issues"]``).

        Failed event evaluations and special points that could not be located, or only
        imprecisely; see :meth:`~contband.continuation._base.Continuer.iterate`.
        """
        return list(self.settings.get("issues", []))

    def special(self, label: str | None = None) -> list[tuple[int, Point]]:
        """Indices and points carrying a label (all labels, or just ``label``)."""
        return [(i, p) for i, p in enumerate(self.points)
                if p.label and (label is None or p.label == label)]


def stack(arrays: list, fill: float, dtype=float) -> np.ndarray | None:
    """Arrays of different shapes (None for a missing one) stacked, padded with ``fill``."""
    present = [np.asarray(a) for a in arrays if a is not None]
    if not present:
        return None
    shape = [max(a.shape[d] for a in present) for d in range(present[0].ndim)]
    out = np.full([len(arrays)] + shape, fill, dtype=dtype)
    for i, a in enumerate(arrays):
        if a is not None:
            a = np.asarray(a)
            out[(i,) + tuple(slice(0, n) for n in a.shape)] = a
    return out
