"""Pieces shared by the command modules: models, option types, checks, tables, progress lines."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Callable

import numpy as np

from contband import quantities
from contband._core import interrupts
from contband._core.checks import MAX_LIST
from contband._core.errors import ParameterError
from contband.analyses.harmonic_control import TOL_RANGE
from contband.continuation.options import MAX_POINTS
from contband.discretizations.harmonic_balance import MAX_HARMONICS
from contband.execution import MAX_RETRIES as MAX_RETRIES  # re-exported: the CLI modules
from contband.execution import MAX_TASKS as MAX_TASKS
from contband.systems._base import System
from contband.systems.coupled_duffing import CoupledDuffing
from contband.systems.duffing import Duffing
from contband.systems.fluid.band import BandInAir
from contband.systems.string.vacuum import VacuumString

#: Models by CLI name, with the default amplitude and frequency ranges of each.
MODELS: dict[str, tuple[type[System], dict[str, str]]] = {
    "duffing": (Duffing, {"amplitude": "0.01:2", "frequency": "0.5:2.5"}),
    "string": (VacuumString, {"amplitude": "0:0.01", "frequency": "0.6:1.0"}),
    "band": (BandInAir, {"amplitude": "0:0.01", "frequency": "0.2:0.3"}),
    "coupled_duffing": (CoupledDuffing, {"amplitude": "0.01:2", "frequency": "0.8:2.0"}),
}
# The bounds of the quantities the analyses take as well are theirs (one bound, one place):
# the harmonic count (MAX_HARMONICS), the points of a branch (MAX_POINTS, below it the
# memory of the points is checked, check_run_size), the accuracy tolerances (TOL_RANGE),
# the retries and the tasks of a run (MAX_RETRIES, MAX_TASKS), the levels of a surface.
#: Most levels located on every backbone (``surface --frequencies``, ``--amplitudes``): the
#: analyses' bound of a list such as ``report_at`` (``frequencies``, ``amplitudes``).
MAX_LEVELS = MAX_LIST

log = logging.getLogger("contband")


# -- parsing: options given once, and which were given ------------------------------------
class _Given:
    """Mixin of the store actions: record that the option was given (see :func:`given`).

    An option given twice takes its last value, as in most command-line tools.
    """

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.__dict__.setdefault("_given", {})[self.dest] = values
        super().__call__(parser, namespace, values, option_string)


class _Store(_Given, argparse._StoreAction):
    pass


class _StoreTrue(_Given, argparse._StoreTrueAction):
    pass


class _StoreConst(_Given, argparse._StoreConstAction):
    pass


class _Append(_Given, argparse._AppendAction):
    pass


def register_actions(parser: argparse.ArgumentParser) -> None:
    """Use the recording actions in ``parser`` (see :func:`given`)."""
    parser.register("action", None, _Store)
    parser.register("action", "store", _Store)
    parser.register("action", "store_true", _StoreTrue)
    parser.register("action", "store_const", _StoreConst)
    parser.register("action", "append", _Append)


def given(args, dest: str) -> bool:
    """True when the option ``dest`` was given on the command line (not its default)."""
    return dest in getattr(args, "_given", {})


def refuse_unused(args, reason: str, *dests: str) -> None:
    """Refuse options the chosen analysis cannot use (naming them and why)."""
    used = [d for d in dests if given(args, d)]
    if used:
        names = ", ".join("--" + d.replace("_", "-") for d in used)
        raise ParameterError(f"{names} cannot be used {reason}")


# -- interrupted runs: one line, what was kept, 128 + signal ----------------------------------
_NOTE: list[Callable[[], str]] = []


def on_interrupt(note: Callable[[], str]) -> None:
    """What an interrupt of the running command keeps: ``note()`` is the line's tail."""
    _NOTE[:] = [note]


def clear_interrupt_note() -> None:
    """Forget the note of an earlier command (commands run in one process in tests)."""
    _NOTE.clear()


def kept_note() -> str | None:
    """What the running command keeps on disk (its :func:`on_interrupt` note), or None."""
    try:
        return _NOTE[0]() if _NOTE else None
    except Exception:  # noqa: BLE001 - the note must never hide the error it comes with
        return None


def stopped(kept: str | None = None) -> int:
    """Print ``contband: interrupted (SIGTERM); <what was kept>``; return 128 + signal."""
    if kept is None:
        kept = kept_note()
    tail = f"; {kept}" if kept else ""
    print(f"contband: interrupted ({interrupts.name()}){tail}", file=sys.stderr)
    return interrupts.exit_code()


def bounded_int(lo: int, hi: int | Callable[[], int], what: str = ""):
    """Argparse type: an integer in ``lo..hi`` (``hi`` may be computed when parsing)."""
    def parse(text: str) -> int:
        top = hi() if callable(hi) else hi
        rule = f"must be an integer >= {lo} and <= {top}{what}"
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{rule}, got {text!r}") from None
        if not lo <= n <= top:
            raise argparse.ArgumentTypeError(f"{rule}, got {text!r}")
        return n
    parse.__name__ = "integer"
    return parse


# -- option values -------------------------------------------------------------------------
def parse_range(text: str, name: str) -> tuple[float, float]:
    """``"A:B"`` -> ``(A, B)`` with a one-line error naming ``--name``."""
    parts = str(text).split(":")
    if len(parts) != 2:
        raise ParameterError(f"--{name} must be START:END, got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--{name} must be two numbers START:END, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--{name} must be two finite numbers START:END, got {text!r}")
    if a == b:
        raise ParameterError(f"--{name} must have START != END, got {text!r}")
    return a, b


def parse_h_range(text: str) -> tuple[int, int]:
    """``"4:32"`` -> ``(4, 32)``: two integers with ``1 <= HMIN <= HMAX <= MAX_HARMONICS``."""
    rule = f"two integers HMIN:HMAX with 1 <= HMIN <= HMAX <= {MAX_HARMONICS}"
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = (int(v) for v in parts)  # int("4.5") fails: no silent truncation
    except ValueError:
        raise ParameterError(f"--h-range must be {rule}, got {text!r}") from None
    if not 1 <= lo <= hi <= MAX_HARMONICS:
        raise ParameterError(f"--h-range must be {rule}, got {text!r}")
    return lo, hi


def parse_harmonics(text: str):
    """``"auto"`` or an integer number of harmonics in 1..:data:`MAX_HARMONICS`."""
    if text == "auto":
        return "auto"
    rule = f"--harmonics must be 'auto' or an integer >= 1 and <= {MAX_HARMONICS}"
    try:
        n = int(text)
    except ValueError:
        raise ParameterError(f"{rule}, got {text!r}") from None
    if not 1 <= n <= MAX_HARMONICS:
        raise ParameterError(f"{rule}, got {n}")
    return n


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1 (``0``, ``-1`` and ``1.5`` are refused)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return n


#: Argparse type of ``--max-points``: an integer in 1..:data:`MAX_POINTS` (the analyses').
max_points = bounded_int(1, MAX_POINTS)


def positive_float(text: str) -> float:
    """Argparse type: a finite number > 0."""
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def seconds(text: str) -> float:
    """Argparse type of ``--max-seconds``: a number > 0, at most ``MAX_SECONDS``."""
    from contband.analyses.limits import MAX_SECONDS

    v = finite_float(text)
    if not 0 < v <= MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"must be a number > 0 and <= {MAX_SECONDS:g} "
                                         f"(seconds), got {text!r}")
    return v


def tolerance(text: str) -> float:
    """Argparse type of ``--tol``, ``--eps2``: a tolerance in the analyses' ``TOL_RANGE``."""
    v = finite_float(text)
    lo, hi = TOL_RANGE
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be a relative tolerance >= {lo:g} and <= "
                                         f"{hi:g}, got {text!r}")
    return v


def _cores() -> int:
    from contband._core.threads import available_cores

    return available_cores()


def finite_float(text: str) -> float:
    """Argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def parse_settings(pairs: list[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``; a name given twice is refused."""
    out = {}
    for item in pairs:
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k or not v:
            raise ParameterError(f"--set expects NAME=VALUE with both parts, got {item!r}")
        if k in out and out[k] != v:
            raise ParameterError(f"--set {k} is given twice ({out[k]} and {v})")
        out[k] = v
    return out


def model_class(name: str) -> type[System]:
    """The model class called ``name`` on the command line."""
    if name not in MODELS:
        raise ParameterError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
    return MODELS[name][0]


def build_model(name: str, pairs: list[str]) -> System:
    """The model called ``name`` with ``--set`` values applied (validated)."""
    cls = model_class(name)
    values = parse_settings(pairs)
    known = {p.name: p for p in cls.parameters}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)} for model '{name}'; "
                             f"valid: {', '.join(known)} (see 'contband params {name}')")
    return cls(**{k: known[k].parse(v) for k, v in values.items()})


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """The positional ``model`` and ``--set NAME=VALUE``."""
    p.add_argument("model", nargs="?", default="string",
                   help=f"model: {', '.join(MODELS)} (default: string; "
                        "parameters: 'contband params MODEL')")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a model parameter (repeatable); see 'contband params MODEL'")


def add_output_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """``--out``, ``--force`` (and nothing else: plots are the trace commands')."""
    p.add_argument("--out", default=None, metavar="FILE.h5",
                   help=f"write {what} to this HDF5 archive (checked before the run)")
    p.add_argument("--force", action="store_true",
                   help="with --out: replace an existing file that is not a contband archive")


def add_accuracy_arguments(p: argparse.ArgumentParser) -> None:
    """``--tol`` (the accuracy contract), ``--eps2`` ([KL09]'s criterion), ``--threads``."""
    p.add_argument("--tol", type=tolerance, default=None, metavar="TOL",
                   help="accuracy of --harmonics auto: relative error of frequency, amplitude "
                        "and Fourier coefficients (default: 1e-4); with a fixed count, check "
                        "and flag every point")
    p.add_argument("--eps2", type=tolerance, default=None, metavar="TOL",
                   help="[KL09]'s criterion instead of --tol: keep the truncation estimate "
                        "eps2 below TOL (the paper uses 0.1)")
    p.add_argument("--threads", type=bounded_int(1, _cores, " (the cores this process may use)"),
                   default=None, metavar="N",
                   help="BLAS/OpenMP threads of the solves, at most the cores (default: 1, "
                        "more for large problems, unless OMP/OPENBLAS/MKL_NUM_THREADS is set)")
    p.add_argument("--h-max", type=bounded_int(1, MAX_HARMONICS), default=None, metavar="N",
                   help="harmonic budget: a branch whose error estimate exceeds --tol with N "
                        "harmonics ends there (status MAX_HARMONICS; default: the end of "
                        "--h-range, 32)")
    p.add_argument("--max-seconds", type=seconds, default=None, metavar="S",
                   help="time budget of each branch: it ends after S seconds (status "
                        "MAX_SECONDS), keeping its points")


def budget_kwargs(args) -> dict:
    """``h_max`` and ``max_seconds`` of the analyses from ``--h-max`` and ``--max-seconds``."""
    return {"h_max": getattr(args, "h_max", None),
            "max_seconds": getattr(args, "max_seconds", None)}


# -- limits: what a run will hold in memory and write to disk ---------------------------------
def point_bytes(model: System, n_harmonics: int, stability: bool = False) -> float:
    """Bytes a stored point of ``model`` takes at ``n_harmonics`` (memory or archive).

    The unknowns ``u`` and the tangent (``(2H + 1) n + 2`` each), the coefficients
    (``(2H + 1) n``), with ``stability`` the Floquet multipliers (``2 (2H + 1) n``
    complex), plus about 2 KiB of scalars and bookkeeping.
    """
    r = (2 * int(n_harmonics) + 1) * int(model.n_dof)
    return 8.0 * (3 * r + 4) + (32.0 * r if stability else 0.0) + 2048.0


def check_run_size(model: System, h_start: int, h_max: int, max_points: int,
                   branches: int = 1, *, out: str | None = None, stability: bool = False,
                   what: str = "") -> None:
    """Refuse a run whose branches cannot fit in memory, or whose archive cannot start.

    The memory needed is at least ``branches * max_points`` points at the first harmonic
    count (every branch is kept until the end). Refused with both numbers before anything
    runs. (How far an archive will grow is not known before the run: a full disk later
    stops the run with every point kept, :mod:`contband.io.files`.)
    """
    from contband._core.resources import format_bytes, require_memory

    per = point_bytes(model, h_start, stability)
    what = what or (f"{branches} branch(es)" if branches > 1 else "the branch")
    require_memory(per * max_points * branches,
                   f"{what} of up to {max_points} points ({format_bytes(per)} per point of "
                   f"model '{model.name}' with {h_start} harmonics; lower --max-points"
                   + (" or the number of tasks)" if branches > 1 else ")"))
    if out:  # room for the archive to start (the run stops, keeping it all, if it fills)
        from contband.io.files import check_space

        check_space(out, option="--out")


def check_mode(mode: int | None, model: System) -> None:
    """``--mode`` cannot exceed the model's DOFs (it has no more linear modes)."""
    if mode is not None and mode > model.n_dof:
        raise ParameterError(f"--mode must be between 1 and {model.n_dof} (model "
                             f"'{model.name}' has {model.n_dof} DOFs), got {mode}")


def harmonic_span(harmonics, h_range: tuple[int, int]) -> tuple[int, int]:
    """``(first, largest)`` harmonic count of ``--harmonics`` with ``--h-range``."""
    if harmonics == "auto":
        return h_range
    return int(harmonics), int(harmonics)


def check_accuracy_options(args) -> None:
    """``--tol`` and ``--eps2`` exclude each other; ``--h-range``, ``--h-max`` need auto."""
    if getattr(args, "tol", None) is not None and getattr(args, "eps2", None) is not None:
        raise ParameterError("--tol (the accuracy contract) and --eps2 ([KL09]'s criterion) "
                             "cannot be used together; give one")
    h = getattr(args, "harmonics", None)
    if h not in (None, "auto") and given(args, "h_range"):
        raise ParameterError(f"--h-range applies to --harmonics auto only; with --harmonics "
                             f"{h} the count is fixed")
    if h not in (None, "auto") and getattr(args, "h_max", None) is not None:
        raise ParameterError(f"--h-max (the harmonic budget) applies to --harmonics auto "
                             f"only; with --harmonics {h} the count is fixed")


# -- checks before computing ---------------------------------------------------------------
def check_paths(args) -> None:
    """Check ``--out`` and ``--plot`` before any computation."""
    if getattr(args, "out", None):
        from contband.io.archive import check_output

        check_output(args.out, force=getattr(args, "force", False))
    if getattr(args, "plot", None):
        from contband.plotting import check_plot_path

        check_plot_path(args.plot)


# -- tables ----------------------------------------------------------------------------------
def _fmt(v: float, width: int) -> str:
    if v is None or not np.isfinite(v):
        return f"{'-':>{width}}"
    return f"{v:{width}.6g}"


def table_columns(branch) -> list[str]:
    """Columns of the summary table: the continued parameter first, then F and A."""
    par = quantities.continued(branch.settings)
    cols = ["lam"] if par else []
    eps2 = branch.settings.get("criterion") == "eps2"
    cols += ["F", "amplitude", "harmonics", "epsilon2" if eps2 else "error_estimate"]
    if branch.points and "stable" in branch.points[-1].data:
        cols.append("stable")
    return cols


def _value(point, key):
    if key == "lam":
        return float(point.lam)
    return point.data.get(key, np.nan)


def summary(branch, elapsed: float) -> str:
    """The table printed after a run: about ten points, the last and every special one.

    Columns: the continued parameter (sweep, fold curve), F (omega in rad/s for the
    Duffing models), A, H, the error estimate (or eps2 with [KL09]'s criterion; ``!``
    where the point misses the tolerance) and, with ``--stability``, ``stable`` (yes/no).
    The rows are every 10th point (where a fixed harmonic count records its estimate),
    about ten of them, the last and every labelled one.
    """
    meta = branch.settings.get("system", {})
    par = quantities.continued(branch.settings)
    cols = table_columns(branch)
    tol = branch.settings.get("tol")
    tol = float(tol) if tol is not None and np.isfinite(float(tol)) else None
    names = {"lam": quantities.header(par, meta) if par else "lam"}
    heads = [names.get(c) or quantities.header(c, meta) for c in cols]
    widths = [max(11, len(h)) if c not in ("harmonics", "stable") else max(3, len(h))
              for c, h in zip(cols, heads)]
    acc = branch.settings.get("accuracy", {})
    fixed = ("" if acc.get("checked", True) else
             f" [fixed H = {branch.settings.get('h_start', '?')}, no tolerance]")
    lines = [f"branch '{branch.name}': {len(branch)} points in {elapsed:.2f} s — "
             f"{branch.message}{fixed}"]
    lines.append(f"{'#':>5} {'label':5} " + " ".join(
        f"{h:>{w}}" if c != "stable" else f"{h:<{w}}" for c, h, w in zip(cols, heads, widths)))
    pts = branch.points
    idx = sorted(set(list(range(0, len(pts), 10 * max(1, round(len(pts) / 100))))
                     + [len(pts) - 1] + [i for i, _ in branch.special()])) if pts else []
    flagged = 0
    for i in idx:
        cells = []
        for c, w in zip(cols, widths):
            v = _value(pts[i], c)
            if c == "harmonics":
                cells.append(f"{int(v) if np.isfinite(v) else 0:{w}d}")
            elif c == "stable":
                cells.append(f"{'-' if not np.isfinite(v) else 'yes' if v > 0.5 else 'no':<{w}}")
            elif c in ("epsilon2", "error_estimate"):
                bad = pts[i].data.get("tolerance_met", True) is False
                flagged += bad
                cells.append((f"{v:{w - 1}.2e}" if np.isfinite(v) else f"{'-':>{w - 1}}")
                             + ("!" if bad else " "))
            else:
                cells.append(_fmt(v, w))
        lines.append(f"{i:5d} {pts[i].label:5} " + " ".join(cells))
    sp = branch.special()
    if sp:
        lines.append("special points: " + ", ".join(_special(i, p, par, meta) for i, p in sp))
    note = branch.settings.get("accuracy", {}).get("note")
    if note:
        lines.append(f"accuracy: {note}")
    if flagged:
        lines.append("! marks the points that miss the tolerance"
                     + (f" {tol:g}" if tol is not None else "")
                     + " (raise --h-range or the harmonics)")
    # what the events could not do: failed evaluations, unlocated or imprecise points
    lines += [f"warning: {rec['detail']} (near s = {rec['s']:.6g})"
              for rec in getattr(branch, "issues", [])]
    return "\n".join(lines)


def _special(i, p, par, meta) -> str:
    parts = []
    if par:
        parts.append(f"{par}={p.lam:.6g}")
    parts.append(f"{quantities.header('F', meta).split('[')[0]}={p.data.get('F', np.nan):.6g}")
    parts.append(f"A={p.data.get('amplitude', np.nan):.6g}")
    return f"{p.label}@{i} ({', '.join(parts)})"


def progress_line(i, point) -> None:
    """One progress line per point on stderr (through logging)."""
    d = point.data
    err = d.get("error_estimate", np.nan)  # a fixed count estimates it at some points only
    log.info("%5d %-2s F=%.6g A=%.5g H=%d err=%s newton=%d", i, point.label,
             d.get("F", np.nan), d.get("amplitude", np.nan), d.get("harmonics", 0),
             f"{err:.1e}" if np.isfinite(err) else "-", point.iterations)
