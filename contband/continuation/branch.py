"""Results of a continuation run: points, labelled special points, and why it ended."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.errors import ParameterError
from contband._core.status import Status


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

    def column(self, key: str) -> np.ndarray:
        """Array of ``point.data[key]`` (or of the attribute ``key``) over all points.

        Points that lack a key some other point has give NaN there (e.g. the stability
        columns of a backbone's exact linear limit).

        Raises
        ------
        ParameterError
            If no point has ``key`` (an empty branch gives an empty array).
        """
        if not self.points:
            return np.array([])
        if hasattr(self.points[0], key) and key != "data":
            return np.array([getattr(p, key) for p in self.points])
        if not any(key in p.data for p in self.points):
            known = sorted({k for p in self.points for k in p.data if not k.startswith("_")})
            raise ParameterError(f"branch '{self.name}' has no column {key!r}; its columns: "
                                 f"{', '.join(known)}, and the point attributes lam, s, "
                                 "iterations, ds, det_sign, label")
        return np.array([p.data.get(key, np.nan) for p in self.points])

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
