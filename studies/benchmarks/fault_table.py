"""The fault table of issue 18: each signal / disk / permission / damage case x each command.

    python studies/benchmarks/fault_table.py [--commands C,...] [--only CASE,...] [--out F]

Every command runs the real ``contband`` entry point (``python -m contband_cli``) on a tiny
problem; ``resume`` is the resume of a surface killed (SIGKILL) after two of its 8 tasks,
and the fault hits the resume. For each case the table shows the exit code and what was
kept: the points and tasks in the archive after the fault, and whether ``contband resume``
then ended identical to an uninterrupted run (``= ref``; times and work counters aside);
for ``reproduce``, whose interrupt line says to run it again, the command run again. The disk
cases run on a small tmpfs (root only; skipped otherwise): "full at start" leaves less
than the minimum free, "fills mid-run" fills the file system with a filler file once the
run has stored some points, then frees it and resumes. The orphan count is the number of
the parent's descendant processes still alive 5 s after a SIGKILL of a run with 2 workers.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

COMMANDS = {
    "backbone": ["backbone", "string", "--set", "n_elements=12", "--amplitude", "0:0.1",
                 "--h-range", "4:8"],
    "response": ["response", "duffing", "--set", "c=0.05", "--set", "k3=1", "--set",
                 "force=0.3", "--frequency", "0.5:3", "--harmonics", "auto", "--eps2",
                 "0.001", "--stability"],
    "sweep": ["sweep", "string", "--set", "n_elements=12", "--parameter", "velocity",
              "--values", "0.1:0.9", "--amplitude", "0.006", "--h-range", "4:8"],
    "batch": ["batch", "duffing", "--parameter", "k3", "--values", "0.5:2", "--count", "8",
              "--amplitude", "0.01:1.5", "--workers", "2"],
    "surface": ["surface", "string", "--set", "n_elements=8", "--velocities", "0.1:0.8:8",
                "--harmonics", "4", "--amplitude", "0:0.006", "--workers", "2"],
    "reproduce": ["reproduce", "--quick", "--sections", "surfaces"],
    # ``contband resume`` of a surface that was killed (SIGKILL) after two of its 8 tasks
    "resume": ["resume", "--workers", "2"],
}


def cmd(*args):
    return [sys.executable, "-m", "contband_cli", *args]


def out_args(name, out: Path):
    return ["--out", str(out.parent / "rep")] if name == "reproduce" else ["--out", str(out)]


def argv(name, out: Path) -> list[str]:
    """The command line of ``name`` writing ``out`` (``resume``: ``out`` is resumed)."""
    if name == "resume":
        return cmd(*COMMANDS[name][:1], str(out), *COMMANDS[name][1:])
    return cmd(*COMMANDS[name], *out_args(name, out))


CUT: list[Path] = []


def cut_surface(tmp: Path) -> Path:
    """A surface archive (and its journal) killed with SIGKILL after 2 of its 8 tasks."""
    if not CUT:
        out = tmp / "cut" / "s.h5"
        out.parent.mkdir()
        proc = subprocess.Popen(argv("surface", out), env=ENV, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while points(out)[1] < 2 and time.monotonic() - t0 < 600 and proc.poll() is None:
            time.sleep(0.02)
        proc.kill()
        proc.wait()
        CUT.append(out)
    return CUT[0]


def place(name, out: Path, tmp: Path) -> None:
    """For ``resume``: put a copy of the cut surface (archive and journal) at ``out``."""
    if name == "resume":
        src = cut_surface(tmp)
        out.parent.mkdir(parents=True, exist_ok=True)
        for f in src.parent.glob(src.name + "*"):
            if not f.name.endswith(".lock"):
                shutil.copy(f, out.parent / f.name.replace(src.name, out.name))


def archive_of(name, out: Path) -> Path:
    return out.parent / "rep" / "reproduce.h5" if name == "reproduce" else out


def points(path: Path) -> tuple[int, int, int]:
    """(points, tasks done, tasks) in an archive, (-1, 0, 0) if it cannot be read."""
    from contband.io.archive import read

    try:
        a = read(path)
    except Exception:  # noqa: BLE001
        return -1, 0, 0
    n = sum(len(t) for t in a.branches.values())
    n += sum(len(t) for s in a.surfaces.values() for t in s.branches.values())
    tasks = [t for s in a.surfaces.values() for t in s.tasks]
    return n, sum(t["status"] == "done" for t in tasks), len(tasks)


def difference(a: Path, b: Path) -> float:
    """Largest |difference| of two archives' tables (inf: not the same branches or tasks)."""
    from contband.io.archive import read

    try:
        x, y = read(a), read(b)
    except Exception:  # noqa: BLE001
        return float("inf")

    def tables(t, u):
        if t.labels != u.labels or t.status != u.status or set(t.columns) != set(u.columns):
            return float("inf")
        worst = 0.0
        for k in t.columns:
            if k == "elapsed" or np.array_equal(t[k], u[k], equal_nan=True):
                continue
            if t[k].shape != u[k].shape or t[k].dtype.kind not in "fiu":
                return float("inf")
            with np.errstate(invalid="ignore"):  # inf - inf: equal ends of a range
                d = np.abs(t[k] - u[k])
            worst = max(worst, float(np.max(d[np.isfinite(d)], initial=0.0)))
        return worst

    if set(x.branches) != set(y.branches) or set(x.surfaces) != set(y.surfaces):
        return float("inf")
    out = max([tables(x.branches[n], y.branches[n]) for n in y.branches], default=0.0)
    for n, s in y.surfaces.items():
        t = x.surfaces[n]
        if [(q["name"], q["status"]) for q in t.tasks] != [(q["name"], q["status"])
                                                           for q in s.tasks] \
                or set(t.branches) != set(s.branches):
            return float("inf")
        out = max([out, *(tables(t.branches[k], s.branches[k]) for k in s.branches)])
    return out


def same(a: Path, b: Path) -> bool:
    """The same tables bit for bit (times and work counters aside)."""
    return difference(a, b) == 0.0


def verdict(arch: Path, ref: Path) -> str:
    """``= ref`` (bit for bit), ``= ref to 5e-16`` (rounding), or ``differs``."""
    d = difference(arch, ref)
    return ", = ref" if d == 0.0 else f", = ref to {d:.0e}" if d < 1e-12 else ", differs"


def recover(name, arch: Path, out: Path) -> subprocess.CompletedProcess:
    """What the interrupt line says to do: ``contband resume``; for reproduce, run it again.

    ``reproduce`` keeps the sections that finished (its archive) and is run again for
    the others (the sections not yet started have no stored call that resume could run).
    """
    args = argv(name, out) if name == "reproduce" else cmd("resume", str(arch))
    return subprocess.run([*args, "--quiet"], env=ENV, capture_output=True, text=True,
                          timeout=1800)


def wait_for_points(proc, path: Path, k: int = 3, timeout: float = 300) -> bool:
    """Wait for ``k`` points more than ``path`` had at the start, tasks still to do."""
    k += max(points(path)[0], 0) if path.exists() else 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and proc.poll() is None:
        if path.exists():
            n, done, total = points(path)
            if n >= k and (total == 0 or done < total):
                return True
        time.sleep(0.02)
    return proc.poll() is None


TMP: list[str] = []


def one_line(err: str) -> str:
    """How many ``contband:`` lines ``err`` has and the last one (temporary folder cut)."""
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("contband:")]
    tb = "Traceback" in err
    text = lines[-1] if lines else "(nothing)"
    for t in TMP:
        text = text.replace(t + "/", "")
    return ("TRACEBACK " if tb else "") + f"{len(lines)} line(s): " + text


def start_until_points(name, out: Path, arch: Path, tmp: Path):
    """Start command ``name`` writing ``out`` and wait until ``arch`` has new points.

    Returns the running process, or None (the process killed and reaped) if it ended
    first.
    """
    place(name, out, tmp)
    proc = subprocess.Popen(argv(name, out), env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if wait_for_points(proc, arch):
        return proc
    proc.kill()
    proc.communicate()
    return None


def run_signal(name, sig, tmp: Path, refs: dict) -> str:
    out = tmp / f"{name}-{sig}.h5"
    arch = archive_of(name, out)
    proc = start_until_points(name, out, arch, tmp)
    if proc is None:
        return "ended before the signal"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=600)
    n, done, total = points(arch)
    kept = f"{n} pts" + (f", {done}/{total} tasks" if total else "")
    r = recover(name, arch, out)
    eq = verdict(arch, refs[name]) if name in refs else ""
    tail = "" if sig == signal.SIGKILL else f"; {one_line(err)[:60]}"
    again = "again" if name == "reproduce" else "resume"
    return f"rc {proc.returncode}; kept {kept}; {again} rc {r.returncode}{eq}{tail}"


def run_startup(name, tmp: Path) -> str:
    place(name, tmp / f"{name}-su.h5", tmp)
    proc = subprocess.Popen(argv(name, tmp / f"{name}-su.h5"), env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    return f"rc {proc.returncode}; {one_line(err)}"


def mount(path: Path, size: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def unmount(path: Path) -> None:
    """Unmount the study's tmpfs; lazily if a process still holds a file there."""
    if subprocess.run(["umount", str(path)], capture_output=True).returncode:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def run_disk_start(name, tmp: Path) -> str:
    mnt = tmp / f"full-{name}"
    size = 40 * 1024
    if name == "resume":  # room for the cut archive, less than the start needs
        src = cut_surface(tmp)
        size += sum(f.stat().st_size for f in src.parent.glob(src.name + "*"))
    if os.geteuid() != 0 or not mount(mnt, f"{size // 4096 * 4}k"):
        return "skipped (needs root)"
    try:
        place(name, mnt / "x.h5", tmp)
        before = {f.name: f.read_bytes() for f in mnt.iterdir()}
        r = subprocess.run(argv(name, mnt / "x.h5"), env=ENV,
                           capture_output=True, text=True, timeout=300)
        left = sorted(p.name for p in mnt.rglob("*") if p.name not in before)
        same_files = all((mnt / k).read_bytes() == v for k, v in before.items())
        kept = f"{len(before)} files unchanged, " if before and same_files else ""
        return (f"rc {r.returncode}; {kept}new {left or 'nothing'}; "
                f"{one_line(r.stderr)[:70]}")
    finally:
        unmount(mnt)


def run_disk_mid(name, tmp: Path, refs: dict) -> str:
    mnt = tmp / f"fill-{name}"
    if os.geteuid() != 0 or not mount(mnt, "8m"):
        return "skipped (needs root)"
    try:
        out = mnt / "x.h5"
        arch = archive_of(name, out)
        proc = start_until_points(name, out, arch, tmp)
        if proc is None:
            return "ended before the disk filled"
        filler = mnt / "filler"
        try:
            with open(filler, "wb") as f:  # fill the file system to the last block
                while True:
                    f.write(b"\0" * 65536)
        except OSError:  # full (perhaps already by the run itself)
            pass
        _, err = proc.communicate(timeout=600)
        n, done, total = points(arch)
        if filler.exists():
            filler.unlink()
        r = recover(name, arch, out)
        eq = verdict(arch, refs[name]) if name in refs else ""
        return (f"rc {proc.returncode}; on disk {n} pts; resume rc {r.returncode}{eq}; "
                f"{one_line(err)[:70]}")
    finally:
        unmount(mnt)


def run_read_only(name, tmp: Path, refs: dict) -> str:
    if name == "reproduce":
        return "n/a (writes a folder)"
    out = tmp / f"ro-{name}.h5"
    if name == "resume":
        place(name, out, tmp)
    else:
        shutil.copy(refs[name], out)
    os.chmod(out, 0o444)
    before = out.read_bytes()
    r = subprocess.run(argv(name, out), env=ENV, capture_output=True, text=True,
                       timeout=300)
    kept = out.read_bytes() == before and oct(out.stat().st_mode & 0o777) == "0o444"
    return f"rc {r.returncode}; {'unchanged, 0444' if kept else 'CHANGED'}; " \
           f"{one_line(r.stderr)[:60]}"


def run_link(name, tmp: Path) -> str:
    """A run writes through a link; a second writer tries every spelling meanwhile."""
    if name == "reproduce":
        return "n/a (writes a folder)"
    from contband._core.errors import ArchiveLockedError
    from contband.io.files import check_output

    target, link = tmp / f"t-{name}.h5", tmp / f"l-{name}.h5"
    place(name, target, tmp)
    link.symlink_to(target.name)
    proc = subprocess.Popen(argv(name, link), env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for_points(proc, target, k=1)
    refused = []
    for spelling in (link, target, tmp / "." / link.name):
        try:
            check_output(spelling)
            refused.append(False)
        except ArchiveLockedError:
            refused.append(True)
    running = proc.poll() is None
    proc.communicate(timeout=600)
    what = ("refused via link, target and ./ (while it ran)" if all(refused) and running
            else f"refused {sum(refused)}/3 (first writer running: {running})")
    return (f"2nd writer {what}; rc {proc.returncode}; link kept: {link.is_symlink()}; "
            f"target written: {target.is_file()}")


def run_damage(tmp: Path, refs: dict) -> dict[str, str]:
    src = refs["surface"]
    data = bytearray(src.read_bytes())
    rng = np.random.default_rng(3)
    rows = {}
    for what in ("info", "plot", "resume"):
        counts = {"one line": 0, "content intact": 0, "other": 0}
        for trial in range(20):
            b = bytearray(data)
            pos = int(rng.integers(len(b) - 8))
            b[pos:pos + 8] = bytes(x ^ 0xFF for x in b[pos:pos + 8])
            p = tmp / f"dmg-{what}-{trial}.h5"
            p.write_bytes(bytes(b))
            args = [what, str(p)] + (["--out", str(tmp / "d.png")] if what == "plot" else [])
            r = subprocess.run(cmd(*args), env=ENV, capture_output=True, text=True, timeout=300)
            lines = r.stderr.strip().splitlines()
            if r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr:
                counts["one line"] += 1
            elif r.returncode == 0 and same(p, src) if what != "resume" else r.returncode == 0:
                counts["content intact"] += 1
            else:
                counts["other"] += 1
        rows[what] = ", ".join(f"{k} {v}" for k, v in counts.items())
    return rows


def orphans(tmp: Path) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
    from test_faults import _alive, _descendants

    proc = subprocess.Popen(cmd(*COMMANDS["batch"], "--count", "16", "--out",
                                str(tmp / "orph.h5")), env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while len(_descendants(proc.pid)) < 4 and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    time.sleep(1.0)
    family = _descendants(proc.pid)
    proc.kill()  # not reaped yet: the workers must not wait for that
    time.sleep(5)
    left = [p for p in family if _alive(p)]
    proc.wait()
    for p in left:
        os.kill(p, signal.SIGKILL)
    return len(left)


def condensed(cell: str) -> str:
    """A short cell for the grid: ``130; 64 pts, 2/8 tasks; = ref`` (one line printed).

    The exit code, what the file kept, whether the recovery (resume, or reproduce run
    again) ended as the uninterrupted run; ``(2 lines)`` or ``TRACEBACK`` where the
    command printed more than its one line.
    """
    import re

    lines = re.search(r"(TRACEBACK )?(\d+) line\(s\)", cell)
    note = ""
    if lines and (lines.group(1) or lines.group(2) != "1"):
        note = f" ({'TRACEBACK, ' if lines.group(1) else ''}{lines.group(2)} lines)"
    out = re.sub(r"^rc (-?\d+); ", r"\1; ", cell)
    out = re.sub(r"; (\d )?line\(s\).*$|; TRACEBACK.*$", "", out)
    out = re.sub(r"(kept|on disk) ", "", out)
    out = re.sub(r"; (resume|again) rc \d+(, )?", "; ", out)
    out = re.sub(r"^2nd writer refused via link, target and \./ \(while it ran\); rc (\d+); "
                 r"link kept: True; target written: True$",
                 r"2nd writer refused; \1; link kept", out)
    out = out.replace("unchanged, 0444", "unchanged, 0444 kept")
    out = out.replace("new nothing", "nothing created").replace("; ; ", "; ")
    return out.rstrip("; ") + note


def grid(rows, names) -> str:
    """The table as cases x commands (the damage and orphan rows below it)."""
    cases = list(dict.fromkeys(c for c, n, _ in rows if n in names))
    cell = {(c, n): v for c, n, v in rows}
    head = "| case | " + " | ".join(names) + " |\n|---|" + "---|" * len(names) + "\n"
    body = "".join("| " + c + " | " + " | ".join(condensed(cell.get((c, n), "")).replace(
        "|", "/") for n in names) + " |\n" for c in cases if not c.startswith(("8-byte",
                                                                             "SIGKILL, 2")))
    rest = "".join(f"| {c} | {n}: {v} |\n" for c, n, v in rows
                   if c.startswith(("8-byte", "SIGKILL, 2")))
    return head + body + ("\n| case | result |\n|---|---|\n" + rest if rest else "")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--only", default=None)
    p.add_argument("--commands", default=",".join(COMMANDS))
    p.add_argument("--out", default=None)
    args = p.parse_args()
    names = args.commands.split(",")
    cases = ["SIGINT", "SIGTERM", "SIGKILL", "start-up Ctrl-C", "disk full at start",
             "disk fills mid-run", "read-only archive", "link + 2nd writer"]
    if args.only:
        cases = [c for c in cases if c in args.only.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="faults-"))
    TMP.append(str(tmp))
    refs = {}
    need = {"SIGINT", "SIGTERM", "SIGKILL", "disk fills mid-run", "read-only archive"}
    if not need & set(cases) and args.only and "damage" not in args.only:
        names_ref = []
    else:
        names_ref = list(names) if need & set(cases) else ["surface"]
    if "resume" in names_ref and "surface" not in names_ref:
        names_ref.append("surface")
    for n in names_ref:
        if n == "resume":
            continue
        out = tmp / f"ref-{n}.h5"
        subprocess.run(cmd(*COMMANDS[n], *out_args(n, out), "--quiet"), env=ENV,
                       capture_output=True, timeout=1800)
        refs[n] = archive_of(n, out)
        if n == "reproduce":
            (tmp / "rep").rename(tmp / "rep-ref")
            refs[n] = tmp / "rep-ref" / "reproduce.h5"
    if "surface" in refs:
        refs["resume"] = refs["surface"]
    rows = []
    for case in cases:
        for n in names:
            t0 = time.monotonic()
            if case in ("SIGINT", "SIGTERM", "SIGKILL"):
                cell = run_signal(n, getattr(signal, case), tmp, refs)
                if n == "reproduce" and (tmp / "rep").exists():
                    shutil.rmtree(tmp / "rep")
            elif case == "start-up Ctrl-C":
                cell = run_startup(n, tmp)
            elif case == "disk full at start":
                cell = run_disk_start(n, tmp)
            elif case == "disk fills mid-run":
                cell = run_disk_mid(n, tmp, refs)
            elif case == "read-only archive":
                cell = run_read_only(n, tmp, refs)
            else:
                cell = run_link(n, tmp)
            rows.append((case, n, cell))
            print(f"| {case} | {n} | {cell} | ({time.monotonic() - t0:.0f} s)", flush=True)
    if not args.only or "damage" in args.only:
        for what, cell in run_damage(tmp, refs).items():
            rows.append(("8-byte flips x20", what, cell))
            print(f"| 8-byte flips x20 | {what} | {cell} |", flush=True)
    if not args.only or "orphans" in args.only:
        n = orphans(tmp)
        rows.append(("SIGKILL, 2 workers", "batch", f"processes left after 5 s: {n}"))
        print(f"| SIGKILL, 2 workers | batch | processes left after 5 s: {n} |", flush=True)
    text = "| case | command | exit code, kept, resume |\n|---|---|---|\n" + "\n".join(
        f"| {c} | {n} | {cell} |" for c, n, cell in rows)
    if args.out:
        Path(args.out).write_text(text + "\n\n" + grid(rows, names))
    print(text)
    print(grid(rows, names))


if __name__ == "__main__":
    main()
