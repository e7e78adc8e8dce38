"""A signal at the hand-over between the command's signal handlers ends the run like any other.

The entry point (:mod:`contband_cli`) handles signals during start-up; :func:`contband.cli.main`
then installs its own handlers (KeyboardInterrupt in the main thread, and a watcher thread
for long factorizations) and the entry point takes over again at the end. An interrupt
raised by the command's handler outside the command's ``try`` escapes to the interpreter,
which then ends the process by SIGINT (exit -2, a traceback) instead of 128 + signal with
one line. Starting the watcher thread can take long on a loaded machine, which is where
``test_ctrl_c_inside_a_long_factorization_ends_promptly`` once got -2: here the windows
are held open on purpose and the signal is sent inside them.
"""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the child: the heavy imports first, then a hand-over window held open until the signal
CHILD = """
import os, sys, threading, time
import contband.cli

def hold():
    os.write(2, b"window\\n")
    time.sleep(30)  # the signal's handler raises KeyboardInterrupt in here

if sys.argv[1] == "start":  # after the command's handlers, before its watcher runs
    start = threading.Thread.start
    def slow(self):
        if self.name == "contband-interrupts":
            hold()
        start(self)
    threading.Thread.start = slow
else:  # after the command returned, before the entry point's handlers are back
    run = contband.cli.main
    def slow_end(argv=None):
        rc = run(argv)
        hold()
        return rc
    contband.cli.main = slow_end
sys.argv = ["contband", "params", "duffing"]
import contband_cli
sys.exit(contband_cli.main())
"""


@pytest.mark.parametrize("window, signum, code", [("start", signal.SIGINT, 130),
                                                  ("end", signal.SIGTERM, 143)])
def test_a_signal_between_the_handlers_ends_with_128_plus_the_signal(window, signum, code):
    # (each fails without the fix: exit -2 and a KeyboardInterrupt traceback)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, window], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert line == "window\n", line + proc.stderr.read()
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, err
    assert err == f"contband: interrupted ({signal.Signals(signum).name})\n"
