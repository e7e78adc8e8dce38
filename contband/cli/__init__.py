"""Command line: ``contband COMMAND [MODEL] [options]``.

Each command lives in its own module of this package and registers its parser with
:func:`register` (``register(subparsers)`` adds the sub-command and sets ``run``):

* :mod:`~contband.cli.reproduce` -- ``reproduce`` (the paper's results, :mod:`contband.paper`);
* :mod:`~contband.cli.trace` -- ``backbone``, ``response``, ``sweep``;
* :mod:`~contband.cli.modes` -- ``modes``;
* :mod:`~contband.cli.surface` -- ``surface``;
* :mod:`~contband.cli.archive` -- ``info``, ``plot``, ``resume`` (archives) and ``batch``
  (many branches in parallel; :mod:`~contband.cli._execution` has the shared
  ``--workers/--executor/--scheduler`` options);
* :mod:`~contband.cli.params` -- ``params``;
* :mod:`~contband.cli.verify` -- ``verify`` (archived points checked by time integration).

Every option is checked before any computation. Errors the library foresees
(:class:`~contband._core.errors.ContbandError`) and bad options print one line
``contband: error: ...`` and exit with code 2; an empty value is refused, never taken as
the default (:func:`check_given_values`); warnings print one line
``contband: warning: ...``. Ctrl-C, SIGTERM or SIGHUP stop the whole run (every command
alike: no further task starts, see :mod:`contband._core.interrupts`) and end it with one
line and the exit code 128 + the signal, after the command has kept what it finished;
inside a long factorization that does not return to Python, the process ends within
:data:`GRACE` seconds anyway. A signal during start-up is handled by the entry point
:mod:`contband_cli`. A closed standard output (``contband ... | head -1``) ends quietly.
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import re
import signal
import sys
import threading
import time
import warnings

from contband._core import interrupts
from contband._core.errors import ContbandError
from contband.cli import _common, archive, modes, params, reproduce, surface, trace, verify

#: Command modules, in the order of ``contband --help``.
COMMANDS = (reproduce, trace, surface, archive, verify, modes, params)
#: Seconds the main thread has to react to Ctrl-C before the process is ended anyway.
GRACE = 2.0

log = logging.getLogger("contband")

# a value that starts with '-' and a digit: a negative number or range, not an option
_NEGATIVE = re.compile(r"^-(\d|\.\d)")


def _version() -> str:
    from contband._version import __version__
    return __version__


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Show ``(default: X)`` for options that have a default, not for None or flags."""

    def _get_help_string(self, action):
        if action.default in (None, False, [], argparse.SUPPRESS) or "default" in (
                action.help or ""):
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (and exit code 2), as the library's."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        _common.register_actions(self)

    def error(self, message: str):
        """Print ``contband: error: message (see 'contband COMMAND --help')``, exit with 2."""
        message = " ".join(message.split())
        print(f"contband: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> Parser:
    """The ``contband`` argument parser with every registered command."""
    p = Parser(
        prog="contband",
        description="Continuation and bifurcation analysis of nonlinear periodic vibrations "
                    "by harmonic balance: backbones, forced responses, parameter sweeps.")
    p.add_argument("--version", action="version", version=f"contband {_version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return p


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings (of the parser and its sub-commands) that take a value."""
    out = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            elif a.option_strings and a.nargs != 0:
                out.update(a.option_strings)
    return out


def join_negative_values(argv: list[str], options: set[str]) -> list[str]:
    """``["--amplitude", "-0.01:0.01"]`` -> ``["--amplitude=-0.01:0.01"]``.

    argparse takes a value that starts with ``-`` for an option unless it is a plain
    negative number, so ``--frequency -1:1`` would fail with "expected one argument".
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in options and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    print(f"contband: warning: {text}", file=file or sys.stderr)


class _Interrupts:
    """Ctrl-C, SIGTERM and SIGHUP: KeyboardInterrupt in the main thread, and a watcher.

    The signal is recorded (:mod:`contband._core.interrupts`) so that every layer knows
    the whole run is to stop and the command ends with ``128 + signal`` (130, 143, 129).
    Inside a section that must not be cut (the final write of an archive,
    :func:`~contband._core.interrupts.deferred`) the interrupt is raised when the
    section ends. Python runs signal handlers only between bytecodes of the main thread,
    so during a long sparse factorization (SuperLU releases the GIL but does not return)
    nothing would happen until it ends. The C-level handler writes the signal to a
    wakeup pipe; a watcher thread reads it and, if the Python handler has not run within
    :data:`GRACE` seconds, prints the one line and ends the process. A second signal
    ends it at once.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self.raised_at: float | None = None
        rfd, wfd = os.pipe()
        os.set_blocking(wfd, False)
        self._rfd = rfd
        signal.set_wakeup_fd(wfd, warn_on_full_buffer=False)
        for s in self.SIGNALS:
            signal.signal(s, self._handler)
        threading.Thread(target=self._watch, name="contband-interrupts", daemon=True).start()

    def _handler(self, signum, frame):
        interrupts.record(signum)
        if self.raised_at is not None:  # second interrupt: the user insists
            _exit_interrupted()
        self.raised_at = time.monotonic()
        if interrupts.is_deferred():  # raised when the section (a final write) ends
            interrupts.defer_pending()
            return
        raise KeyboardInterrupt

    def _watch(self) -> None:
        while True:
            try:
                data = os.read(self._rfd, 16)
            except OSError:  # pragma: no cover
                return
            if not data:  # pragma: no cover
                return
            if data and interrupts.received() is None:
                interrupts.record(data[0])
            deadline = time.monotonic() + GRACE
            while time.monotonic() < deadline:
                if self.raised_at is not None:
                    break  # the main thread is handling it (writing what it finished)
                time.sleep(0.05)
            else:
                _exit_interrupted()


def _exit_interrupted() -> None:
    try:
        sys.stderr.write(f"contband: interrupted ({interrupts.name()})\n")
        sys.stderr.flush()
    finally:
        os._exit(interrupts.exit_code())


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``contband`` command; returns the exit code."""
    interrupts.reset()
    _common.clear_interrupt_note()
    try:
        if argv is None and threading.current_thread() is threading.main_thread():
            # a real command line, not a call from Python. Inside the try: a signal right
            # after the handlers are installed (the watcher's start can take a while on a
            # loaded machine) is an interrupt like any other, not an uncaught one (which
            # Python turns into death by SIGINT, exit -2)
            _Interrupts()
        return _main(argv)
    except KeyboardInterrupt:  # at any moment: while parsing, or while reporting an error
        return _common.stopped()


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    raw = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(join_negative_values(raw, _value_options(parser)))
        check_given_values(parser, args)
    except SystemExit as exc:  # --help, --version, or a one-line option error
        return int(exc.code or 0)
    args.argv = raw  # the command line, for the "to go on" hints
    quiet = getattr(args, "quiet", True)
    # contband's progress lines at INFO; other libraries (Dask, matplotlib) warnings only
    logging.basicConfig(level=logging.WARNING, format="%(message)s", stream=sys.stderr)
    logging.getLogger("contband").setLevel(logging.WARNING if quiet else logging.INFO)
    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        try:
            from contband._core import scope, threads

            with (threads.limit(getattr(args, "threads", None)), threads.solving(0, False),
                  scope.run()):
                rc = args.run(args)
            sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
            return rc
        except ContbandError as exc:
            print(f"contband: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return _common.stopped()
        except MemoryError:  # an estimate that fell short: still one line
            print("contband: error: out of memory (the estimate before the run fell short; "
                  "lower the size of the request)", file=sys.stderr)
            return 2
        except BrokenPipeError:
            # the reader of stdout went away: end quietly (no traceback at exit either)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 0
        except OSError as exc:  # e.g. a plot on a full disk, a name too long: where, why
            where = f"{exc.filename}: " if exc.filename else ""
            kept = _common.kept_note() if exc.errno in (errno.ENOSPC, errno.EDQUOT) else None
            print(f"contband: error: {where}{exc.strerror or exc}"
                  f"{f'; {kept}' if kept else ''}", file=sys.stderr)
            return 2


def _subparser(parser: argparse.ArgumentParser, args) -> argparse.ArgumentParser:
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return a.choices[args.command]
    return parser  # pragma: no cover


def check_given_values(parser: Parser, args) -> None:
    """Refuse an empty value (``--out ""``, ``--set ""``): it is never taken as "the default".

    Every option of the chosen command whose value is text is checked, so that no
    command falls back to a default (or to "no file") on an empty string.
    """
    sub = _subparser(parser, args)
    for a in sub._actions:
        if a.dest in ("help", "run", "command") or not hasattr(args, a.dest):
            continue
        value = getattr(args, a.dest)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str) and not v.strip():
                what = a.option_strings[-1] if a.option_strings else a.dest
                sub.error(f"{what} must not be empty (leave the option out for its default)")
