"""``contband reproduce [--quick | --full] [--out DIR]``: the paper's results in one command.

Writes ``DIR/report.md`` (every number [KL09] quotes beside ours, with the difference,
the resolution it was computed at and a one-line explanation, then each section's
tables and figures), the figures as PNG, ``DIR/reproduce.h5`` (every branch) and
``DIR/values.json``. See :mod:`contband.paper`.
"""

from __future__ import annotations

import sys

from contband.cli._common import on_interrupt
from contband.cli._execution import (
    add_execution_arguments,
    check_execution,
    executor_from_args,
)


def register(sub) -> None:
    """Add the ``reproduce`` command."""
    from contband.paper.reproduce import EXPECTED, SECTIONS

    p = sub.add_parser(
        "reproduce", help="reproduce [KL09]: report.md with every quoted number beside "
                          "ours, the figures (Figs. 2-9, Table 1) and an archive",
        description=f"Reproduce Koivurova & Laukkanen (2009). Default: measured "
                    f"{EXPECTED['default'] / 60:.1f} min on 2 cores (load "
                    f"{EXPECTED['load']}, 2 workers; longer when other jobs share the "
                    f"cores); --quick {EXPECTED['quick']} s there (coarse: a first look); "
                    f"--full: the paper's 34 speeds under the accuracy contract and the "
                    f"finest meshes of the convergence studies (11 min measured at load "
                    f"1.3-2.4).")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_const", dest="mode", const="quick",
                   help="coarse meshes and few speeds (a first look) instead of the default "
                        "resolution")
    g.add_argument("--full", action="store_const", dest="mode", const="full",
                   help="the finest resolution (11 min measured) instead of the default "
                        "one")
    p.add_argument("--out", default="reproduce", metavar="DIR",
                   help="output folder: report.md, figures, reproduce.h5 (default: "
                        "./reproduce)")
    p.add_argument("--sections", default=None, metavar="S1,S2",
                   help=f"run only these sections, of {','.join(SECTIONS)} (default all)")
    p.add_argument("--force", action="store_true",
                   help="overwrite DIR/reproduce.h5 even if it is not a contband archive")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--keep-states", action="store_true",
                   help="also archive the continuation states of the finished branches "
                        "(default: only what a finished branch needs: results, labels, "
                        "settings, Fourier coefficients)")
    add_execution_arguments(p)
    for action in p._actions:
        if action.dest == "workers":
            action.help = "parallel worker processes (default: one per core)"
    p.set_defaults(run=run, mode="default", workers=None)


def run(args) -> int:
    """Run every section, print where the report is and which sections failed."""
    from contband.execution import cores
    from contband.paper.reproduce import check_out, check_sections, reproduce

    if args.workers is None:  # every section runs independent cases: every core
        args.workers = cores()
    sections = check_sections(args.sections.split(",")) if args.sections else None
    check_out(args.out)
    check_execution(args)
    from pathlib import Path

    from contband.io.files import check_space

    check_space(Path(args.out) / "reproduce.h5", option="--out")  # before the folder exists
    on_interrupt(lambda: _kept(Path(args.out)))
    with executor_from_args(args) as execution:
        done = reproduce(
            args.mode, args.out, sections=sections, execution=execution, force=args.force,
            log=(lambda line: None) if args.quiet else None, command=sys.argv,
            keep_states=args.keep_states)
    for name, why in done.failures.items():
        print(f"contband: error: section {name} did not finish: {why}", file=sys.stderr)
    print(f"wrote {done.report}")
    return 1 if done.failures else 0


def _kept(out) -> str:
    """The interrupt line's account of what the run in ``out`` keeps.

    The report, and the archive once a section archived a branch (it is written with the
    first one).
    """
    kept = [str(out / name) for name in ("report.md", "reproduce.h5") if (out / name).exists()]
    if not kept:
        return "no section finished; run the command again"
    return (" and ".join(kept) + (" keep" if len(kept) > 1 else " keeps")
            + " the sections that finished; run the command again for the others")
