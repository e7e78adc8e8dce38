"""What :func:`contband.analyses.verify.verify` returns and which points it checks.

:class:`PointCheck` is one point's verification, :class:`Verification` one branch's (with
the printed report, :meth:`Verification.lines`), :func:`select_points` turns a ``points``
specification into indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contband._core.errors import ParameterError

#: Points checked by default: the labelled ones and about this many spread along the branch.
DEFAULT_SPREAD = 8


@dataclass
class PointCheck:
    """The verification of one point (docs/theory.md §10 defines every measure).

    Attributes
    ----------
    index, label, F, amplitude, harmonics
        The point: its index on the branch, label, frequency, amplitude, HB harmonics.
    kind
        ``forced``, ``free`` (autonomous, conservative) or ``EPMC`` (autonomous with the
        artificial damping term of a dissipative model).
    periods
        Periods integrated from the HB state (1 for an unstable point).
    multiplier, multiplier_source
        Largest Floquet multiplier magnitude (trivial ones of free orbits removed) and
        where it comes from: ``monodromy`` (the shooting below), ``stored`` (the branch's
        own, ``stability=True``), ``Hill`` or ``Hill~`` (Hill's method on a truncated
        basis or reduced fluid: an estimate).
    defect
        :math:`\\|q(T) - q(0)\\|_\\infty / A` of the trajectory from the HB state (free: at
        its first return); ``defect_velocity`` the same for :math:`v/|\\omega|`.
    distance
        :math:`\\max_t\\|q(t) - q_{HB}(t)\\|_\\infty / A` over the integrated periods.
    error
        :math:`\\max_t\\|q^*(t) - q_{HB}(t)\\|_\\infty / A`, with :math:`q^*` the true periodic
        orbit found by Newton shooting (:mod:`contband.analyses.shooting`): the HB error
        itself; NaN where shooting was not done or did not converge.
    frequency_error
        Free vibration: :math:`|T^* - T|/T` (the true period at the same amplitude when
        shot, else that of the first return).
    limit
        What ``distance`` is held to when there is no ``error``: tol times the Floquet
        growth over the integrated periods.
    ok
        The point meets the contract.
    skipped
        Not checked (``note`` says why).
    """

    index: int
    label: str = ""
    F: float = math.nan
    amplitude: float = math.nan
    harmonics: int = -1
    kind: str = ""
    periods: int = 0
    multiplier: float = math.nan
    multiplier_source: str = ""
    defect: float = math.nan
    defect_velocity: float = math.nan
    distance: float = math.nan
    error: float = math.nan
    frequency_error: float = math.nan
    limit: float = math.nan
    ok: bool = False
    skipped: bool = False
    note: str = ""
    seconds: float = 0.0
    steps: int = 0


@dataclass
class Verification:
    """The result of :func:`~contband.analyses.verify.verify` for one branch."""

    branch: str
    tol: float
    model: str
    integrator: dict[str, Any]
    rows: list[PointCheck] = field(default_factory=list)
    n_points: int = 0

    @property
    def checked(self) -> list[PointCheck]:
        """Rows of the points that were integrated (not skipped)."""
        return [r for r in self.rows if not r.skipped]

    @property
    def ok(self) -> bool:
        """True when some point was checked and every checked point meets the contract."""
        return bool(self.checked) and all(r.ok for r in self.checked)

    def lines(self) -> list[str]:
        """The report: header, one row per point, a summary line."""
        it = self.integrator
        out = [f"branch '{self.branch}': {self.model}; {len(self.rows)} of {self.n_points} "
               "points"]
        if it.get("states"):
            out.append(f"  time integration: {it['method']}, rtol {it['rtol']:.0e}, atol rtol "
                       f"x amplitude per state, exact {it['jacobian']} Jacobian "
                       f"({it['states']} states); tol {self.tol:g}")
        out.append(f"  {'point':>5} {'label':5} {'F':>10} {'amplitude':>10} {'H':>3} "
                   f"{'kind':6} {'T':>2} {'|mu|':>15} {'defect':>8} {'distance':>8} "
                   f"{'error':>8} {'dfreq':>8}  ok")
        for r in self.rows:
            mu = (f"{r.multiplier:.4g} {r.multiplier_source}" if math.isfinite(r.multiplier)
                  else "-")
            if r.skipped:
                vals = f"{'':6} {'':>2} {mu:>15} {'':>8} {'':>8} {'':>8} {'':>8}  skipped"
            else:
                vals = (f"{r.kind:6} {r.periods:2d} {mu:>15} {_e(r.defect)} "
                        f"{_e(r.distance)} {_e(r.error)} {_e(r.frequency_error)}  "
                        f"{'yes' if r.ok else 'NO'}")
            out.append(f"  {r.index:5d} {r.label or '-':5} {r.F:10.6g} {r.amplitude:10.4g} "
                       f"{r.harmonics:3d} {vals}" + (f"  ({r.note})" if r.note else ""))
        bad = [r for r in self.checked if not r.ok]
        n = len(self.checked)
        if not n:
            out.append("  nothing verified: no selected point could be integrated")
        elif bad:
            out.append(f"  {len(bad)} of {n} checked points miss the contract (tol "
                       f"{self.tol:g}): {', '.join(str(r.index) for r in bad)}")
        else:
            out.append(f"  all {n} checked points meet the contract (tol {self.tol:g})")
        skipped = len(self.rows) - n
        if skipped:
            out[-1] += f"; {skipped} skipped (see their notes)"
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


def _e(x: float) -> str:
    return f"{x:8.1e}" if math.isfinite(x) else f"{'-':>8}"


def select_points(spec, labels: list[str]) -> list[int]:
    """Indices of the points chosen by ``spec`` on a branch with these point labels.

    ``None`` or ``"auto"``: the labelled points and about :data:`DEFAULT_SPREAD` spread
    evenly (first and last included); ``"all"``; ``"special"`` (labelled points); or a
    comma-separated list (or a sequence) of indices (negative from the end), ranges
    ``I:J`` (inclusive) and labels (``LP``: every fold, ``LP2``: the second).
    """
    n = len(labels)
    if spec is None or spec == "auto":
        spread = np.unique(np.linspace(0, n - 1, min(n, DEFAULT_SPREAD)).round().astype(int))
        return sorted(set(spread.tolist()) | {i for i, lb in enumerate(labels) if lb})
    if spec == "all":
        return list(range(n))
    if spec == "special":
        return [i for i, lb in enumerate(labels) if lb]
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    out: set[int] = set()
    rule = ("points must be 'auto', 'all', 'special' or a comma-separated list of indices "
            f"(0..{n - 1}, negative from the end), ranges I:J and labels (LP, LP2, ...)")
    for item in items:
        text = str(item).strip()
        try:
            if ":" in text:
                a, b = (_index(int(v), n) for v in text.split(":"))
                if b < a:
                    raise ValueError
                out.update(range(a, b + 1))
            elif text.lstrip("-").isdigit():
                out.add(_index(int(text), n))
            else:
                out.update(_by_label(text, labels))
        except ParameterError:
            raise
        except ValueError:
            raise ParameterError(f"{rule}; got {text!r}") from None
    return sorted(out)


def _index(i: int, n: int) -> int:
    j = i + n if i < 0 else i
    if not 0 <= j < n:
        raise ValueError
    return j


def _by_label(text: str, labels: list[str]) -> list[int]:
    base = text.rstrip("0123456789")
    idx = [i for i, lb in enumerate(labels) if lb == base]
    if base and not idx and base.isalpha() and base.isupper():
        have = sorted({lb for lb in labels if lb})
        raise ParameterError(f"points: the branch has no point labelled {base!r} (its "
                             f"labels: {', '.join(have) or 'none'})")
    if not base or not idx:
        raise ValueError
    if base == text:
        return idx
    k = int(text[len(base):])
    if not 1 <= k <= len(idx):
        raise ValueError
    return [idx[k - 1]]


__all__ = ["DEFAULT_SPREAD", "PointCheck", "Verification", "select_points"]
