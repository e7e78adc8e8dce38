"""``contband verify FILE``: check archived points against the accuracy contract in time.

Each chosen point of each chosen branch is integrated in time from its HB state
(:func:`contband.analyses.verify.verify`: stiff implicit integration with the exact
Jacobian, the band's fluid through its modal state model) and its periodicity defect
and distance from the HB orbit are compared with the tolerance. One table per branch;
a branch whose model cannot be rebuilt or integrated gets one line saying why. Exit
code 0 when every checked point meets the contract, 1 otherwise (2: bad options).
"""

from __future__ import annotations

import logging

from contband._core.errors import ContbandError, ParameterError
from contband.analyses.verify import MAX_PERIODS
from contband.cli._common import _cores, bounded_int, positive_float, tolerance

log = logging.getLogger("contband")


def register(sub) -> None:
    """Add the ``verify`` command."""
    v = sub.add_parser(
        "verify", help="check archived points by time integration (the accuracy contract)",
        description="Integrate the model in time from the HB state of archived points and "
                    "report the periodicity defect and the distance from the HB orbit "
                    "against the tolerance (exit code 1 if a point misses it).")
    v.add_argument("file", help="archive (.h5)")
    v.add_argument("--branch", action="append", default=None, metavar="NAME",
                   help="branch to check (repeatable; surface branches as SURFACE/TASK; "
                        "default: every branch)")
    v.add_argument("--points", default="auto", metavar="SPEC",
                   help="'auto' (labelled points and about 8 spread along the branch), "
                        "'all', 'special', or a comma-separated list of indices (negative "
                        "from the end), ranges I:J and labels (LP, LP2, ...)")
    v.add_argument("--periods", type=bounded_int(1, MAX_PERIODS), default=None, metavar="N",
                   help="periods integrated from the HB state (default: 3; 1 for a point "
                        "known to be unstable)")
    v.add_argument("--tol", type=tolerance, default=None, metavar="TOL",
                   help="tolerance checked (default: the branch's, else 1e-4)")
    v.add_argument("--rtol", type=positive_float, default=None, metavar="R",
                   help="integrator tolerance (default: min(1e-7, 1e-3 TOL); 100 times "
                        "smaller for BDF)")
    v.add_argument("--method", choices=("Radau", "BDF"), default="Radau",
                   help="implicit integrator of scipy's solve_ivp")
    v.add_argument("--threads", type=bounded_int(1, _cores, " (the cores this process may "
                                                "use)"), default=None, metavar="N",
                   help="BLAS/OpenMP threads (default: 1, more for large models)")
    v.add_argument("--quiet", action="store_true", help="no progress lines")
    v.set_defaults(run=run_verify)


def _branches(path, names):
    """The archive's branches by name (surface branches as ``surface/task``), checked."""
    from contband.io.archive import load

    tables = load(path)
    if not tables:
        raise ParameterError(f"{path} has no branches to verify")
    if not names:
        return tables
    unknown = [n for n in names if n not in tables]
    if unknown:
        raise ParameterError(f"--branch {unknown[0]!r} is not in {path}; its branches: "
                             f"{', '.join(tables)}")
    return {n: tables[n] for n in names}


def _stored_system(table):
    """The model from the branch's stored call, if there is one (imports its module)."""
    from contband.io.archive import decode_value

    call = table.attrs.get("call") or {}
    stored = (call.get("kwargs") or {}).get("system")
    if stored is None:
        return None
    try:
        return decode_value(stored)
    except (ContbandError, TypeError, ValueError):
        return None


def _system(table):
    """The model of ``table``: from its settings, with the stored call's class if needed."""
    from contband.analyses.verify import system_from_settings

    try:
        return system_from_settings(table.settings)
    except ParameterError:
        if _stored_system(table) is None:  # decoding imports a user model's module
            raise
        return system_from_settings(table.settings)


def _progress(done, total, row) -> None:
    what = ("skipped" if row.skipped else
            f"defect {row.defect:.1e} distance {row.distance:.1e} error {row.error:.1e} "
            f"{'ok' if row.ok else 'MISSES'}")
    log.info("  %d/%d point %d: %s (%.1f s, %d steps)", done, total, row.index, what,
             row.seconds, row.steps)


def run_verify(args) -> int:
    """Verify the chosen branches; 0 if every checked point meets the contract."""
    from contband.analyses.tracer import DEFAULT_TOL
    from contband.analyses.verify import select_points, verify

    tables = _branches(args.file, args.branch)
    for name, t in tables.items():  # bad options: one line before any computation
        if len(t):
            select_points(args.points, t.labels)
        tol = args.tol or t.settings.get("tol") or DEFAULT_TOL
        if args.rtol is not None and args.rtol > 1e-2 * tol:
            raise ParameterError(f"--rtol must be well below the tolerance (<= 1e-2 x "
                                 f"{tol:g} for branch '{name}'), got {args.rtol:g}")
    ok = True
    for name, t in tables.items():
        try:
            system = _system(t)
            log.info("branch '%s': %d points", name, len(t))
            res = verify(t, system, points=args.points, periods=args.periods, tol=args.tol,
                         method=args.method, rtol=args.rtol,
                         progress=None if args.quiet else _progress)
        except ContbandError as exc:
            print(f"branch '{name}': cannot be verified: {' '.join(str(exc).split())}")
            ok = False
            continue
        res.branch = name
        for line in res.lines():
            print(line)
        ok &= res.ok
    return 0 if ok else 1
