"""The ``contband`` command's entry point: a quiet Ctrl-C from the first instant.

Importing :mod:`contband.cli` takes seconds (numpy, scipy, the models). A Ctrl-C (or
SIGTERM, SIGHUP) meanwhile would end in a ``KeyboardInterrupt`` traceback from deep inside
an import. This module imports nothing heavy: it installs handlers that end the process
at once with one line and the exit code ``128 + signal`` (nothing has been computed
yet), then hands over to :func:`contband.cli.main`, which installs its own handlers (keep
what finished, then exit) before running a command.
"""

from __future__ import annotations

import os
import signal
import sys

#: The signals that end a run: Ctrl-C, ``kill``, a closed terminal.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _quit(signum, frame):  # pragma: no cover - exercised in a subprocess
    try:
        os.write(2, b"contband: interrupted\n")
    finally:
        os._exit(128 + signum)


def main() -> int:
    """Run ``contband`` with quiet signal handling during start-up and shutdown."""
    for s in STOP_SIGNALS:
        signal.signal(s, _quit)
    from contband.cli import main as run

    try:
        rc = run()
    except KeyboardInterrupt:  # a signal between the command's end and the handlers below
        from contband._core import interrupts

        os.write(2, f"contband: interrupted ({interrupts.name()})\n".encode())
        rc = interrupts.exit_code()
    finally:
        for s in STOP_SIGNALS:  # interpreter shutdown: nothing left to keep
            signal.signal(s, _quit)
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
