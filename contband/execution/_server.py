"""Imported only by the fork server of the local workers: a quiet end of a late start.

A worker that the fork server starts while the client is shutting its pool down (a
Ctrl-C just as the workers start) finds the pool's semaphores already gone: unpickling
its start-up data raises ``FileNotFoundError`` inside ``multiprocessing``, before any
contband code runs in it, and the fork server prints that traceback on the terminal
with ``sys.excepthook``, under the run's one "interrupted" line. Nobody waits for that
worker any more, so this module (in the fork server's preload list, never imported
elsewhere) makes the hook silent for exactly that failure; any other failure to start
is printed as before (the client sees a broken pool and reports it too).
"""

from __future__ import annotations

import sys
import traceback


def _started_late(exc_type, tb) -> bool:
    """True for a ``FileNotFoundError`` raised while a worker unpickled its start-up data."""
    if exc_type is None or not issubclass(exc_type, FileNotFoundError):
        return False
    frames = traceback.extract_tb(tb)
    return any(f.name == "_main" and f.filename.endswith("spawn.py") for f in frames)


def quiet_hook(exc_type, exc, tb, _default=sys.excepthook) -> None:
    """``sys.excepthook`` of the fork server: silent for a worker started too late."""
    if _started_late(exc_type, tb):
        return
    _default(exc_type, exc, tb)


sys.excepthook = quiet_hook
