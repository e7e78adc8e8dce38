"""Which signal asked this process to stop, and sections that finish before it acts.

The command line (:mod:`contband.cli`) turns SIGINT, SIGTERM and SIGHUP into a
``KeyboardInterrupt`` in the main thread and records the signal here, so that every
layer below can tell that the *whole run* is to stop (not just the task that caught
the interrupt) and the command can end with the conventional exit code ``128 + signal``
(130 for Ctrl-C, 143 for SIGTERM, 129 for a closed terminal).

:func:`deferred` marks a section that must not be cut in the middle, such as the final
write of an archive: a signal that arrives inside it is recorded and raised as
``KeyboardInterrupt`` when the section ends. In a plain Python session (no command line)
nothing is recorded and Python's own ``KeyboardInterrupt`` applies.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_state = {"signal": None, "deferred": 0, "pending": False}
_lock = threading.Lock()


def record(signum: int) -> None:
    """Remember that ``signum`` asked the process to stop (called by the handler)."""
    with _lock:
        if _state["signal"] is None:
            _state["signal"] = int(signum)


def received() -> int | None:
    """The signal that asked the run to stop, or None."""
    return _state["signal"]


def exit_code() -> int:
    """``128 + signal`` (130 for SIGINT when none was recorded: a plain Ctrl-C)."""
    return 128 + (_state["signal"] or signal.SIGINT)


def name() -> str:
    """``"SIGTERM"``, ``"SIGINT"``, ...: the signal that stopped the run."""
    try:
        return signal.Signals(_state["signal"] or signal.SIGINT).name
    except ValueError:  # pragma: no cover - not a known signal number
        return f"signal {_state['signal']}"


def is_deferred() -> bool:
    """True inside :func:`deferred`: the handler records the signal and returns."""
    return _state["deferred"] > 0


def defer_pending() -> None:
    """The handler met a deferred section: raise when it ends."""
    _state["pending"] = True


@contextmanager
def deferred() -> Iterator[None]:
    """A section a signal does not cut: it is raised as ``KeyboardInterrupt`` at the end."""
    _state["deferred"] += 1
    try:
        yield
    finally:
        _state["deferred"] -= 1
    if _state["deferred"] == 0 and _state["pending"]:
        _state["pending"] = False
        raise KeyboardInterrupt


def reset() -> None:
    """Forget a recorded signal (tests, and a new command run in the same process)."""
    with _lock:
        _state.update(signal=None, deferred=0, pending=False)
