"""Why contband does not append to HDF5 in place: kill writers with SIGKILL, reopen.

Run from the repository root::

    python studies/benchmarks/archive_kill_experiment.py           # 20 kills per mode
    python studies/benchmarks/archive_kill_experiment.py --trials 3

Three writers append 64-value rows in a loop until they are killed (SIGKILL) at a
random moment after they started writing (0.1-1.0 s later):

* ``swmr``   -- HDF5 SWMR (``libver="latest"``, datasets created first, then
  ``f.swmr_mode = True``; each row: ``resize`` + write + ``flush``);
* ``plain``  -- a group per row, ``f.flush()`` after each (no SWMR);
* ``journal``-- contband's :class:`~contband.io.archive.ArchiveWriter` (journal + atomic
  snapshots), read back with :func:`contband.io.archive.read`.

For each killed file it tries ``h5py.File(path, "r")`` (what a plain h5py user does),
then ``h5py.File(path, "r", swmr=True)``, and counts the files that opened and whose
rows are all readable. It also times the ``fsync`` that ``durable=True`` adds per record.
"""

from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

WRITER = textwrap.dedent('''
    import sys, numpy as np
    mode, path = sys.argv[1], sys.argv[2]
    if mode == "journal":
        import contband as cb
        from contband.continuation.branch import Branch, Point
        from contband.io.archive import ArchiveWriter
        w = ArchiveWriter(path, snapshot_interval=0.05)
        br = Branch(name="rows", settings={})
        w.on_start(br)
        print("ready", flush=True)
        i = 0
        while True:
            p = Point(np.full(64, float(i)), float(i), np.zeros(65), data={"i": i})
            br.points.append(p)
            w.on_point(br, p)
            i += 1
    import h5py
    if mode == "swmr":
        f = h5py.File(path, "w", libver="latest")
        d = f.create_dataset("x", (0, 64), maxshape=(None, 64), chunks=(16, 64), dtype="f8")
        f.swmr_mode = True
        print("ready", flush=True)
        i = 0
        while True:
            d.resize((i + 1, 64)); d[i] = i; d.flush(); i += 1
    f = h5py.File(path, "w")
    print("ready", flush=True)
    i = 0
    while True:
        g = f.create_group(f"p{i}"); g["x"] = np.full(64, i); g.attrs["i"] = i
        f.flush(); i += 1
''')


def _check(mode: str, path: Path) -> tuple[bool, bool]:
    """(opens with plain h5py, opens at all with every row readable)."""
    code = textwrap.dedent(f'''
        import sys, h5py, numpy as np
        mode, path = {mode!r}, {str(path)!r}
        def rows(f):
            if "x" in f:
                x = f["x"][()]
                assert all(np.all(x[i] == i) for i in range(len(x)))
            else:
                for k in f:
                    assert np.all(f[k]["x"][()] == int(k[1:]))
        if mode == "journal":
            from contband.io.archive import read
            t = read(path).branches["rows"]
            assert len(t) > 0 and all(t["i"] == range(len(t)))
            h5py.File(path, "r").close()
            print("plain ok"); sys.exit(0)
        try:
            with h5py.File(path, "r") as f:
                rows(f)
            print("plain ok"); sys.exit(0)
        except Exception:
            pass
        try:
            with h5py.File(path, "r", swmr=True) as f:
                rows(f)
            print("swmr ok")
        except Exception as e:
            print("fail", type(e).__name__)
    ''')
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    out = r.stdout.strip()
    return out == "plain ok", out in ("plain ok", "swmr ok")


def fsync_cost(n: int = 100, size: int = 4000) -> float:
    """Median seconds of ``os.write`` + ``os.fsync`` of ``size`` bytes (a journal record)."""
    import os
    import statistics

    with tempfile.TemporaryDirectory(dir=".") as tmp:
        fd = os.open(Path(tmp) / "j", os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            os.write(fd, b"x" * size)
            os.fsync(fd)
            times.append(time.perf_counter() - t0)
        os.close(fd)
    return statistics.median(times)


def main(trials: int = 20, seed: int = 1) -> dict[str, tuple[int, int, int]]:
    """Per mode: (trials, files plain h5py opens, files readable at all)."""
    rng = random.Random(seed)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("swmr", "plain", "journal"):
            plain = readable = 0
            for k in range(trials):
                path = Path(tmp) / f"{mode}{k}.h5"
                proc = subprocess.Popen([sys.executable, "-c", WRITER, mode, str(path)],
                                        stdout=subprocess.PIPE, text=True)
                proc.stdout.readline()  # "ready": the file exists, rows are being written
                time.sleep(rng.uniform(0.1, 1.0))
                proc.kill()
                proc.wait()
                proc.stdout.close()
                a, b = _check(mode, path)
                plain += a
                readable += b
            out[mode] = (trials, plain, readable)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    args = ap.parse_args()
    for mode, (n, plain, readable) in main(args.trials).items():
        print(f"{mode:8s} killed {n}: opened by plain h5py.File(path) {plain}/{n}, "
              f"readable at all (also swmr=True) {readable}/{n}")
    print(f"fsync of a 4 kB journal record here: {1e3 * fsync_cost():.1f} ms (median)")
