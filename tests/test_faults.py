"""Faults across the commands (issue 18): signals, orphans, full disks, permissions, damage.

Every case runs a tiny problem (a few seconds). Signals go to the real command
(``python -m contband_cli``, the console script's entry point) in a subprocess; the disk,
permission and damage cases are in-process (``contband.cli.main``) with the fault
injected (``os.write`` raising ENOSPC, a read-only file, flipped bytes), and on a real
tiny tmpfs where the test runs as root. What each case must show: the exit code
(``128 + signal``, 2 for a refusal), exactly one line on stderr from the interrupt or
error, every finished point kept, unfinished tasks recorded as unfinished, and a
``contband resume`` that ends identical to an uninterrupted run.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

import contband as cb
from contband.analyses.surface import Surface
from contband.cli import main
from contband.io import files
from contband.io.archive import ArchiveWriter, journal_path, read

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
#: A surface of 8 tiny backbones (fixed H = 4): long enough to be cut, a few seconds.
SURFACE = ["surface", "string", "--set", "n_elements=8", "--velocities", "0.1:0.8:8",
           "--harmonics", "4", "--amplitude", "0:0.006", "--quiet"]
#: A batch of 6 Duffing backbones.
BATCH = ["batch", "duffing", "--parameter", "k3", "--values", "0.5:2", "--count", "6",
         "--amplitude", "0.01:1.5", "--quiet"]


def _cmd(*args):
    return [sys.executable, "-m", "contband_cli", *args]


def _run(*args, timeout=300):
    return subprocess.run(_cmd(*args), env=ENV, capture_output=True, text=True,
                          timeout=timeout)


def _one_line(err: str, start: str) -> str:
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith(start), err
    return lines[0]


def _same_tables(a, b):
    assert a.labels == b.labels and a.status == b.status, (a.name, a.status, b.status)
    assert set(a.columns) == set(b.columns)
    for k in a.columns:
        if k != "elapsed":
            assert np.array_equal(a[k], b[k], equal_nan=True), (a.name, k)
    for p, q in zip(a.record.points, b.record.points):
        for k in ("u", "tangent", "coefficients", "multipliers", "control"):
            assert (p[k] is None) == (q[k] is None), (a.name, k)
            assert p[k] is None or np.array_equal(p[k], q[k], equal_nan=True), (a.name, k)


def _same_archives(got, want):
    """Branches, surfaces and task tables equal (times and dates aside)."""
    a, b = read(got), read(want)
    assert set(a.branches) == set(b.branches)
    for name in b.branches:  # the settings too (the surface index); the work counts aside
        _same_tables(a.branches[name], b.branches[name])
        drop = ("counters",)
        assert ({k: v for k, v in a.branches[name].settings.items() if k not in drop}
                == {k: v for k, v in b.branches[name].settings.items() if k not in drop})
    assert set(a.surfaces) == set(b.surfaces)
    for name, s in b.surfaces.items():
        t = a.surfaces[name]
        keys = ("name", "value", "status", "message", "attempts", "call")
        assert [[x[k] for k in keys] for x in t.tasks] == [[x[k] for k in keys]
                                                          for x in s.tasks]
        assert set(t.branches) == set(s.branches)
        for bn in s.branches:
            _same_tables(t.branches[bn], s.branches[bn])


def _start(args, out):
    return subprocess.Popen(_cmd(*args, "--out", str(out)), env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _tasks_done(out) -> int:
    try:
        a = read(out)
    except cb.ContbandError:
        return -1
    return sum(t["status"] == "done" for s in a.surfaces.values() for t in s.tasks)


def _signal_after(proc, out, sig, n_done=1, total=8, timeout=120):
    """Send ``sig`` once ``n_done`` (but not all) tasks are stored; return the outputs."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and proc.poll() is None:
        if out.exists() and n_done <= _tasks_done(out) < total:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=120)
    return stdout, err


def _here(*args) -> int:
    """The command in this process (references and resumes: no second start-up)."""
    return main(list(args))


@pytest.fixture(scope="module")
def surface_ref(tmp_path_factory):
    ref = tmp_path_factory.mktemp("ref") / "surface.h5"
    assert _here(*SURFACE, "--out", str(ref)) == 0
    return ref


# -- signals: the whole run stops, what finished is kept, resume completes it ------------------
def test_ctrl_c_stops_the_whole_surface_and_resume_completes_it(surface_ref, tmp_path):
    out = tmp_path / "s.h5"
    proc = _start(SURFACE, out)
    _, err = _signal_after(proc, out, signal.SIGINT)
    assert proc.returncode == 130
    line = _one_line(err, "contband: interrupted (SIGINT); ")
    assert f"{out} keeps" in line and f"contband resume {out}" in line
    a = read(out)
    tasks = a.surfaces["surface"].tasks
    done = [t for t in tasks if t["status"] == "done"]
    assert 1 <= len(done) < len(tasks)  # stopped: not carried on with the other velocities
    for t in tasks:  # an interrupted backbone keeps its points and stays unfinished
        br = a.surfaces["surface"].branches.get(t["name"])
        if br is not None and br.status == "STOPPED_BY_USER":
            assert t["status"] == "pending" and "interrupted after" in t["message"]
    assert "surface" not in a.branches  # the index comes with the last backbone
    assert _here("resume", str(out), "--quiet") == 0
    _same_archives(out, surface_ref)
    surf = Surface.from_tables(cb.load(out))
    assert len(surf) == 8 and not journal_path(out).exists()


def test_sigkill_then_an_interrupted_resume_then_resume_give_the_surface(surface_ref,
                                                                       tmp_path):
    out = tmp_path / "k.h5"
    proc = _start(SURFACE, out)
    _signal_after(proc, out, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    assert _here("info", str(out)) == 0
    proc = subprocess.Popen(_cmd("resume", str(out), "--quiet", "--workers", "2"), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = _signal_after(proc, out, signal.SIGTERM, n_done=_tasks_done(out) + 1)
    assert proc.returncode == 143
    _one_line(err, "contband: interrupted (SIGTERM); ")
    assert _here("resume", str(out), "--quiet", "--workers", "2") == 0
    _same_archives(out, surface_ref)
    assert Surface.from_tables(cb.load(out)).velocities.size == 8


def test_sigterm_stops_a_parallel_batch_and_resume_completes_it(tmp_path):
    ref, out = tmp_path / "ref.h5", tmp_path / "b.h5"
    assert _here(*BATCH, "--out", str(ref)) == 0
    proc = _start([*BATCH, "--workers", "2"], out)
    _, err = _signal_after(proc, out, signal.SIGTERM, total=6)
    assert proc.returncode == 143
    _one_line(err, "contband: interrupted (SIGTERM); ")
    s = read(out).surfaces["backbone_vs_k3"]
    assert any(t["status"] != "done" for t in s.tasks)
    assert _here("resume", str(out), "--quiet", "--workers", "2") == 0
    _same_archives(out, ref)


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _fork_server_hook(_=0):
    """In a worker: is the fork server's quiet hook there, and what does it silence?"""
    from contband.execution import _server

    code = compile("def _main():\n    raise FileNotFoundError(2, 'No such file')\n",
                   "/usr/lib/python3/multiprocessing/spawn.py", "exec")
    space: dict = {}
    exec(code, space)
    try:
        space["_main"]()
    except FileNotFoundError as exc:
        late = _server._started_late(type(exc), exc.__traceback__)
    try:
        raise FileNotFoundError(2, "elsewhere")
    except FileNotFoundError as exc:
        other = _server._started_late(type(exc), exc.__traceback__)
    return sys.excepthook is _server.quiet_hook, late, other


def test_a_worker_started_during_shutdown_prints_no_traceback():
    # A Ctrl-C just as the workers start: a worker forked after the pool has gone fails
    # to unpickle its semaphores (FileNotFoundError in multiprocessing.spawn._main) and
    # the fork server printed that traceback under the one "interrupted" line (1 of 8
    # runs of the fault table). The fork server's hook is silent for exactly that.
    from contband.execution import Task, run_tasks

    [(hooked, late, other)] = run_tasks([Task(_fork_server_hook, {})], workers=2)
    assert hooked and late and not other
    assert "contband.execution._server" not in sys.modules  # only in the fork server


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="counts processes in /proc")
def test_no_process_outlives_a_killed_parent_with_two_workers(tmp_path):
    proc = _start([*BATCH, "--count", "12", "--workers", "2"], tmp_path / "o.h5")
    t0 = time.monotonic()
    while len(_descendants(proc.pid)) < 3 and time.monotonic() - t0 < 60:  # server + 2
        time.sleep(0.05)
    time.sleep(0.5)
    family = _descendants(proc.pid)
    assert len(family) >= 3
    proc.kill()
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in family) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [p for p in family if _alive(p)]
    for p in left:  # do not leave them to the next test
        os.kill(p, signal.SIGKILL)
    assert left == []


def test_ctrl_c_during_start_up_is_one_quiet_line():
    proc = subprocess.Popen(_cmd("backbone", "duffing", "--quiet"), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)  # inside the imports (they take more than a second)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip() == "contband: interrupted" or err.strip().startswith(
        "contband: interrupted (SIGINT)"), err  # if the imports were already done


def test_sigterm_of_a_trace_command_keeps_the_points_and_resumes(tmp_path):
    args = ["backbone", "string", "--set", "n_elements=12", "--amplitude", "0:0.1",
            "--h-range", "4:8"]
    ref, out = tmp_path / "ref.h5", tmp_path / "t.h5"
    assert _here(*args, "--quiet", "--out", str(ref)) in (0, 1)
    proc = _start(args, out)
    lines = 0
    while lines < 6:  # progress lines of finished points
        line = proc.stderr.readline()
        assert line, "the run ended before it could be interrupted"
        lines += line.strip()[:1].isdigit()
    proc.send_signal(signal.SIGTERM)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1].startswith("contband: interrupted (SIGTERM); ")
    assert len(read(out).branches["backbone"]) >= 6
    assert _here("resume", str(out), "--quiet") in (0, 1)
    _same_archives(out, ref)


# -- full disk ------------------------------------------------------------------------------
def test_a_full_disk_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(files, "free_bytes", lambda path: 10_000.0)
    out = tmp_path / "full.h5"
    assert main(["backbone", "duffing", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "only 9.77 KiB free" in _one_line(err, "contband: error: --out")
    assert list(tmp_path.iterdir()) == []  # no archive, no lock, no temporary


def _failing_writes(monkeypatch, after: int):
    """``os.write`` raises ENOSPC after ``after`` more calls (journal and snapshots)."""
    real = os.write
    count = [0]

    def write(fd, data):
        count[0] += 1
        if count[0] > after:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)


def test_disk_full_mid_run_says_what_is_on_disk_and_resume_recovers(tmp_path, monkeypatch,
                                                                    capsys):
    out = tmp_path / "a.h5"
    args = ["backbone", "string", "--set", "n_elements=8", "--amplitude", "0:0.01",
            "--quiet", "--out", str(out)]
    assert main(args) in (0, 1)  # a good archive to start from
    capsys.readouterr()
    want = read(out).branches["backbone"]
    _failing_writes(monkeypatch, 25)
    assert main(args) == 2
    monkeypatch.undo()
    line = _one_line(capsys.readouterr().err, "contband: error: cannot write")
    assert "no space left on the device" in line
    kept = read(out)  # exactly what the message says
    n_all = len(kept.branches["backbone"])
    assert f"({n_all} points in all)" in line and "contband resume" in line
    assert journal_path(out).exists() and kept.branches["backbone"].status == "RUNNING"
    for p in out.parent.iterdir():
        assert not p.name.startswith(".a.h5.tmp-")  # no temporary left
    assert main(["resume", str(out), "--quiet"]) in (0, 1)  # space is back
    _same_tables(read(out).branches["backbone"], want)


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None,
                    reason="needs root to mount a tiny tmpfs")
def test_a_real_tiny_disk_refuses_then_fills_with_one_line(tmp_path):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=40k", "tmpfs", str(mnt)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        r = _run("backbone", "duffing", "--quiet", "--out", str(mnt / "x.h5"))
        assert r.returncode == 2 and "free on its file system" in _one_line(
            r.stderr, "contband: error:")
        assert list(mnt.iterdir()) == []  # not even an empty lock file
    finally:
        subprocess.run(["umount", str(mnt)])


# -- permissions and links ------------------------------------------------------------------
def test_a_read_only_archive_is_never_replaced(tmp_path, capsys):
    out = tmp_path / "ro.h5"
    assert main(["backbone", "duffing", "--quiet", "--max-points", "3", "--out", str(out)]) == 1
    os.chmod(out, 0o444)
    before = out.read_bytes()
    for argv in (["backbone", "duffing", "--quiet", "--out", str(out)],
                 ["resume", str(out)],
                 ["batch", "duffing", "--parameter", "k3", "--values", "1:2", "--count", "2",
                  "--out", str(out)]):
        assert main(argv) == 2
        assert "is read-only (mode 0444)" in _one_line(capsys.readouterr().err,
                                                       "contband: error:")
    assert out.read_bytes() == before and stat.S_IMODE(out.stat().st_mode) == 0o444
    assert [p.name for p in tmp_path.iterdir()] == ["ro.h5"]


def test_the_mode_of_a_replaced_archive_is_kept(tmp_path):
    out = tmp_path / "m.h5"
    assert main(["backbone", "duffing", "--quiet", "--max-points", "3", "--out", str(out)]) == 1
    os.chmod(out, 0o600)
    assert main(["backbone", "duffing", "--quiet", "--max-points", "4", "--out", str(out)]) == 1
    assert stat.S_IMODE(out.stat().st_mode) == 0o600 and len(read(out).branches["backbone"]) == 4


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None,
                    reason="needs root for a read-only mount")
def test_a_read_only_directory_is_refused_before_the_run(tmp_path, capsys):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", str(mnt)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        assert main(["backbone", "duffing", "--quiet", "--out", str(mnt / "x.h5")]) == 2
        assert "is not writable" in _one_line(capsys.readouterr().err, "contband: error:")
    finally:
        subprocess.run(["umount", str(mnt)])


def test_links_are_followed_and_locked_through_every_spelling(tmp_path, capsys):
    target, link = tmp_path / "target.h5", tmp_path / "link.h5"
    link.symlink_to(target.name)
    assert main(["backbone", "duffing", "--quiet", "--max-points", "3", "--out", str(link)]) == 1
    assert link.is_symlink() and target.is_file() and len(read(link).branches["backbone"]) == 3
    capsys.readouterr()
    with ArchiveWriter(target):  # a first writer holds the lock ...
        for spelling in (link, target, tmp_path / "." / "link.h5"):
            assert main(["backbone", "duffing", "--quiet", "--out", str(spelling)]) == 2
            assert "is being written by another process" in _one_line(
                capsys.readouterr().err, "contband: error:")
    with ArchiveWriter(link):  # ... and through the link
        with pytest.raises(cb.ArchiveLockedError):
            ArchiveWriter(target)
    assert link.is_symlink()


def test_link_loops_fifos_and_directories_give_one_line(tmp_path, capsys):
    loop = tmp_path / "loop.h5"
    loop.symlink_to(loop.name)
    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    (tmp_path / "dir.h5").mkdir()
    for path in (loop, fifo, tmp_path / "dir.h5", tmp_path / "missing.h5"):
        for argv in (["info", str(path)], ["plot", str(path)], ["resume", str(path)],
                     ["backbone", "duffing", "--quiet", "--out", str(path)]):
            if argv[-1] == str(path) and argv[0] == "backbone" and path.name == "missing.h5":
                continue  # a new archive: fine
            t0 = time.monotonic()
            assert main(argv) == 2, argv
            assert time.monotonic() - t0 < 10  # no read of a FIFO that blocks for ever
            _one_line(capsys.readouterr().err, "contband: error:")
        with pytest.raises(cb.ContbandError):
            cb.load(path)


# -- damaged files --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_archive(tmp_path_factory):
    path = tmp_path_factory.mktemp("dmg") / "ok.h5"
    cb.write(path, [cb.backbone(cb.Duffing(), (0.01, 1.0), max_points=30),
                    cb.forced_response(cb.Duffing(c=0.1, force=0.1), (0.5, 2.0),
                                       max_points=30)])
    return path


def test_damaged_archives_give_one_line_in_every_reader(small_archive, tmp_path, capsys):
    data = small_archive.read_bytes()
    rng = np.random.default_rng(7)
    refused = 0
    for trial in range(20):
        b = bytearray(data)
        pos = int(rng.integers(len(b) - 8))
        b[pos:pos + 8] = bytes(x ^ 0xFF for x in b[pos:pos + 8])
        path = tmp_path / f"d{trial}.h5"
        path.write_bytes(bytes(b))
        try:
            tables = cb.load(path)
        except cb.ArchiveError as exc:
            assert "\n" not in str(exc)
            refused += 1
            for argv in (["info", str(path)], ["plot", str(path), "--out",
                                                str(tmp_path / "p.png")],
                         ["resume", str(path)]):
                assert main(argv) == 2
                _one_line(capsys.readouterr().err, "contband: error:")
            continue
        ok = cb.load(small_archive)  # unused bytes flipped: the content is intact
        for name, t in ok.items():
            for k in t.columns:
                assert np.array_equal(t[k], tables[name][k], equal_nan=True), (pos, k)
    assert refused >= 10  # most flips hit checksummed data or structure


def test_a_damaged_journal_record_keeps_the_records_before_it(tmp_path, caplog):
    out = tmp_path / "j.h5"
    w = ArchiveWriter(out, snapshot_interval=1e9)  # one snapshot: the rest in the journal
    br = cb.backbone(cb.Duffing(), (0.01, 1.0), max_points=10, sink=w)
    w._journal.append({"t": "point", "b": "no such branch", "p": {}})  # fits nothing
    w._journal.append({"t": "rewind", "b": "backbone", "n": 2})  # valid, but after it
    w._journal.close()  # abandoned, as a killed writer leaves it
    w._lock.release()
    a = read(out)
    assert len(a.branches["backbone"]) == len(br) == 10
    assert "record" in caplog.text and "does not fit the archive" in caplog.text


# -- Dask as documented ---------------------------------------------------------------------
def test_dask_local_cluster_serves_no_dashboard_and_stays_quiet(capfd):
    pytest.importorskip("distributed")
    import urllib.error
    import urllib.request

    from contband.execution import dask_client

    with dask_client(workers=1) as client:
        info = client.scheduler_info()
        assert info["address"].startswith("tcp://127.0.0.1:")
        port = info["services"]["dashboard"]  # the scheduler's bare HTTP server
        assert port != 8787
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
        assert client.submit(abs, -3).result() == 3
    assert "INFO" not in capfd.readouterr().err


def test_a_full_disk_outside_the_archive_says_what_is_kept(monkeypatch, capsys):
    # e.g. a figure or report of reproduce on a disk that filled: an OSError without a
    # file name still ends in one line, with what the command keeps on disk
    from contband.cli import _common
    from contband.cli import reproduce as reproduce_cli

    def full(args):
        _common.on_interrupt(lambda: "rep/reproduce.h5 keeps the sections that finished")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(reproduce_cli, "run", full)
    assert main(["reproduce", "--quick", "--sections", "linear"]) == 2
    line = _one_line(capsys.readouterr().err, "contband: error: No space left on device; ")
    assert line.endswith("rep/reproduce.h5 keeps the sections that finished")


# -- every command, through the fault study (slow: a reference run of each) -----------------
def _study():
    sys.path.insert(0, str(os.path.join(os.path.dirname(__file__), "..", "studies",
                                        "benchmarks")))
    import fault_table

    return fault_table


@pytest.mark.slow
@pytest.mark.parametrize("command", ["backbone", "response", "sweep", "batch", "surface",
                                     "resume", "reproduce"])
def test_every_command_stops_on_sigterm_keeps_its_points_and_recovers(command, tmp_path):
    ft = _study()
    ft.TMP.append(str(tmp_path))
    base = "surface" if command == "resume" else command
    ref = tmp_path / f"ref-{base}.h5"
    subprocess.run(ft.argv(base, ref) + ["--quiet"], env=ENV, capture_output=True,
                   timeout=1800, cwd=tmp_path)
    if base == "reproduce":
        (tmp_path / "rep").rename(tmp_path / "rep-ref")
        ref = tmp_path / "rep-ref" / "reproduce.h5"
    cell = ft.run_signal(command, signal.SIGTERM, tmp_path, {command: ref})
    assert cell.startswith("rc 143; kept "), cell
    assert "1 line(s): contband: interrupted (SIGTERM)" in cell and "TRACEBACK" not in cell
    # bit for bit, reproduce too: run again, it recomputes the unfinished sections and
    # tasks, and a branch's bits do not depend on what ran before it in the process
    assert " rc 0, = ref" in cell or " rc 1, = ref" in cell, cell


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason="mounts a tmpfs")
@pytest.mark.parametrize("command", ["backbone", "response", "sweep", "batch", "surface",
                                     "resume", "reproduce"])
def test_every_command_refuses_a_full_disk_before_it_starts(command, tmp_path):
    ft = _study()
    ft.TMP.append(str(tmp_path))
    cell = ft.run_disk_start(command, tmp_path)
    if cell.startswith("skipped"):
        pytest.skip(cell)
    assert cell.startswith("rc 2; ") and "new nothing" in cell, cell
    assert "1 line(s): contband: error: " in cell and ": onl" in cell, cell  # only N free
