"""Command line: ``contband COMMAND [MODEL] [options]``.

Each command lives in its own module of this package and registers its parser with
:func:`register` (``register(subparsers)`` adds the sub-command and sets ``run``):

* :mod:`~contband.cli.trace` -- ``backbone``, ``response``, ``sweep``;
* :mod:`~contband.cli.modes` -- ``modes``;
* :mod:`~contband.cli.archive` -- ``info``, ``plot``, ``resume`` (archives) and ``batch``
  (many branches in parallel; :mod:`~contband.cli._execution` has the shared
  ``--workers/--executor/--scheduler`` options).

Errors the library foresees (:class:`~contband._core.errors.ContbandError`) print one
line ``contband: error: ...`` and exit with code 2. Ctrl-C (or SIGTERM) ends a run with
one line and exit code 130, after the command has kept what it finished. A closed
standard output (``contband ... | head -1``) ends quietly.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys

from contband._core.errors import ContbandError
from contband.cli import archive, modes, trace

#: Command modules, in the order of ``contband --help``.
COMMANDS = (trace, modes, archive)

log = logging.getLogger("contband")


def _version() -> str:
    from contband import __version__
    return __version__


def build_parser() -> argparse.ArgumentParser:
    """The ``contband`` argument parser with every registered command."""
    p = argparse.ArgumentParser(
        prog="contband",
        description="Continuation and bifurcation analysis of nonlinear periodic vibrations "
                    "by harmonic balance: backbones, forced responses, parameter sweeps.")
    p.add_argument("--version", action="version", version=f"contband {_version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return p


def _sigterm(signum, frame):  # pragma: no cover - exercised by the OS
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``contband`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    quiet = getattr(args, "quiet", True)
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO,
                        format="%(message)s", stream=sys.stderr)
    if argv is None:  # a real command line, not a call from Python
        signal.signal(signal.SIGTERM, _sigterm)
    try:
        return args.run(args)
    except ContbandError as exc:
        print(f"contband: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("contband: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away: end quietly (no traceback at exit either)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
