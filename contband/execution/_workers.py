"""Local worker processes that die with their parent and stop a task on request.

A worker of :class:`LocalPool` (a ``ProcessPoolExecutor`` on the ``forkserver`` context)
is forked by the fork server, not by the client, and blocks on a pipe that other workers
also hold open: when the client dies (SIGKILL, out of memory), nothing would end it.
:func:`init` therefore

* asks Linux to SIGKILL it when its parent (the fork server) dies
  (``prctl(PR_SET_PDEATHSIG)``; the fork server itself ends when the client's end of
  its "alive" pipe closes), and
* starts a watchdog thread that ends it within :data:`WATCH_INTERVAL` seconds once the
  client process is gone (dead, or a zombie not yet reaped) or the worker has been
  re-parented (any platform); the fork server then ends as well (its "alive" pipe,
  which every worker holds, closes with the last of them);

and installs a handler of SIGINT, SIGTERM and SIGHUP that interrupts the running task
(``KeyboardInterrupt``, which the tracer turns into a branch that keeps its finished
points, ``Status.STOPPED_BY_USER``) and makes every later task refuse to start. Between
tasks the signal is only recorded: a Ctrl-C in the terminal (sent to the whole process
group) never kills a worker with a traceback.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor

#: Seconds between two checks of the watchdog.
WATCH_INTERVAL = 0.5
_PR_SET_PDEATHSIG = 1

_state = {"running": False, "stop": False}


def _parent_death_signal() -> None:
    """SIGKILL this process when its parent dies (Linux; elsewhere the watchdog does it)."""
    if not sys.platform.startswith("linux"):  # pragma: no cover
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog remains
        pass


def _alive(pid: int) -> bool:
    """True while ``pid`` runs; a zombie (killed, not yet reaped by its parent) is dead.

    The zombie matters: every worker holds the fork server's "alive" pipe open (the
    client hands it to each new process), so the server ends only after the workers, and
    a client whose own parent has not reaped it yet must already count as gone.
    """
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] not in (b"Z", b"X")
    except FileNotFoundError:
        return False
    except (OSError, IndexError):  # no /proc: ask the kernel
        pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process: it exists
        return True
    return True


def _watch(client: int, parent: int) -> None:
    stop = threading.Event()
    while not stop.wait(WATCH_INTERVAL):
        if os.getppid() != parent or not _alive(client):
            os._exit(1)  # the client is gone: nobody will read a result


def _on_signal(signum, frame):
    _state["stop"] = True
    if _state["running"]:
        raise KeyboardInterrupt


def init(client: int) -> None:
    """Initializer of every worker: die with the client, stop a task on a signal."""
    parent = os.getppid()
    _parent_death_signal()
    if not _alive(client) or parent == 1:  # the client died before we got here
        os._exit(1)
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _on_signal)
    threading.Thread(target=_watch, args=(client, parent), name="contband-watchdog",
                     daemon=True).start()


class running:
    """Context of one task in a worker: a signal now interrupts it (see :func:`init`)."""

    def __enter__(self) -> None:
        if _state["stop"]:  # the run was interrupted: start nothing new
            raise KeyboardInterrupt
        _state["running"] = True

    def __exit__(self, *exc) -> None:
        _state["running"] = False


class LocalPool:
    """Local worker processes that can be restarted when one of them dies."""

    def __init__(self, n: int) -> None:
        self.n = n
        self._pool = self._new()

    def _new(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        # forkserver: workers fork from a clean server that imported contband once
        # (fast start, and no fork of this process's BLAS or pyfftw threads)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["contband", "contband.execution._workers",
                                    "contband.execution._server"])
        return ProcessPoolExecutor(max_workers=self.n, mp_context=ctx, initializer=init,
                                   initargs=(os.getpid(),))

    def submit(self, fn, *args):
        """Submit ``fn(*args)``."""
        return self._pool.submit(fn, *args)

    def renew(self) -> None:
        """Replace a broken pool by a new one."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new()

    def processes(self) -> list:
        """The live worker processes."""
        return [p for p in list(getattr(self._pool, "_processes", {}).values())
                if p.is_alive()]

    def interrupt(self) -> None:
        """Ask every worker to stop its task (SIGINT: it returns what it finished)."""
        for proc in self.processes():
            try:
                os.kill(proc.pid, signal.SIGINT)
            except OSError:  # pragma: no cover - it just ended
                pass

    def shutdown(self, kill: bool = False) -> None:
        """Stop the workers (pending tasks are cancelled; ``kill``: running ones too)."""
        if kill:
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)
