"""Archives: layout and round trip, refusals with one line, crash safety, resume."""

import os
import random
import re
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

import contband as cb
from contband.cli import main
from contband.io import archive as arc
from contband.io.archive import ArchiveWriter, check_output, read, write

#: A forced Duffing response whose harmonic count rises (4 -> 6) and falls (-> 5 -> 4),
#: with two folds and stability: every kind of restart state of the tracer.
RUN = ["response", "duffing", "--set", "c=0.05", "--set", "k3=1", "--set", "force=0.3",
       "--frequency", "0.5:3", "--harmonics", "auto", "--eps2", "0.001", "--stability"]
# the default accuracy contract: extrapolated estimates, re-solves near the tolerance, H 5-4
RUN_TOL = RUN[:-3] + ["--stability"]
PROGRESS = re.compile(r"^\s*(\d+) ")


@pytest.fixture(scope="module")
def branches():
    bb = cb.backbone(cb.VacuumString(velocity=0.5), (0.0, 0.01))
    fr = cb.forced_response(cb.Duffing(c=0.05, k3=1.0, force=0.3), (0.5, 3.0),
                            harmonics="auto", eps2=1e-3, stability=True)
    return bb, fr


def _one_line(exc_info):
    text = str(exc_info.value)
    assert "\n" not in text and text
    return text


def _same_tables(a, b, skip=("elapsed",)):
    assert a.labels == b.labels and a.status == b.status
    assert set(a.columns) == set(b.columns)
    for k in a.columns:
        if k not in skip:
            assert np.array_equal(a[k], b[k], equal_nan=True), k
    for k in ("u", "tangent", "coefficients", "multipliers"):
        x = [p[k] for p in a.record.points]
        y = [p[k] for p in b.record.points]
        for u, v in zip(x, y):
            assert (u is None) == (v is None) and (u is None or np.array_equal(u, v)), k


# -- layout and round trip -------------------------------------------------------------
def test_round_trip_identical_arrays_and_metadata(tmp_path, branches):
    bb, fr = branches
    path = tmp_path / "rt.h5"
    write(path, [bb, fr], command=["test"])
    a = read(path)
    assert a.format_version == 2 and a.recovered == 0 and a.writer is None
    assert a.attrs["contband_version"] == cb.__version__ and a.attrs["command"] == '["test"]'
    for br in (bb, fr):
        t = a.branches[br.name]
        assert len(t) == len(br) and t.status == br.status.name
        assert t.labels == [p.label for p in br.points]
        for k in ("F", "amplitude", "epsilon2", "omega"):
            assert np.array_equal(t[k], br.column(k), equal_nan=True)
        assert np.array_equal(t["harmonics"], br.column("harmonics").astype(int))
        assert np.array_equal(t["lam"], br.lam) and np.array_equal(t["ds"], br.column("ds"))
        assert t.settings["analysis"] == br.settings["analysis"]
        assert t.parameters == br.settings["system"]["parameters"]
        back = t.to_branch()
        for i, (p, q) in enumerate(zip(br.points, back.points)):
            assert np.array_equal(p.u, q.u) and np.array_equal(p.tangent, q.tangent)
            assert (p.lam, p.s, p.ds, p.iterations, p.det_sign, p.label) == \
                   (q.lam, q.s, q.ds, q.iterations, q.det_sign, q.label)
            h = p.data["_x"].shape[0]  # zero padding above H is exact
            assert np.array_equal(q.data["_x"], p.data["_x"])
            assert np.all(t.coefficients[i, h:] == 0)
    mu = a.branches["response"].multipliers
    assert mu is not None and np.iscomplexobj(mu)
    assert np.array_equal(mu[0][~np.isnan(mu[0])], fr.points[0].data["_multipliers"])


def test_plain_h5py_layout_with_dimension_scales(tmp_path, branches):
    path = tmp_path / "l.h5"
    write(path, branches[1])
    with h5py.File(path) as f:
        assert f.attrs["format_version"] == 2 and f.attrs["kind"] == "contband archive"
        g = f["branches/response"]
        n = g.attrs["n_points"]
        assert g["table/F"].shape == (n,) and g["table/label"].shape == (n,)
        assert g["index"].is_scale and g["lam"].is_scale
        assert [d.name for d in g["table/F"].dims[0].values()][:3] == \
               ["/branches/response/index", "/branches/response/s", "/branches/response/lam"]
        assert g["states/coefficients"].shape[:2] == (n, 2 * g["table/harmonics"][()].max() + 1)
        assert list(g["special/label"].asstr()[()]) == ["AM", "LP", "LP", "EP"]
        assert g.attrs["model"] == "duffing" and "Duffing" in g.attrs["model_class"]


def test_write_refuses_empty_duplicate_and_bad_names_and_keeps_the_old_file(tmp_path,
                                                                           branches):
    bb, fr = branches
    path = tmp_path / "keep.h5"
    write(path, bb)
    before = path.read_bytes()
    with pytest.raises(cb.ParameterError, match="at least one"):
        write(path, [])
    with pytest.raises(cb.ParameterError, match="repeated: backbone"):
        write(path, [bb, bb])
    bad = cb.Branch(points=fr.points, status=fr.status, name="a/b", settings=fr.settings)
    with pytest.raises(cb.ParameterError, match="without '/'"):
        write(path, [fr, bad])
    assert path.read_bytes() == before
    write(path, fr, mode="a")
    assert set(cb.load(path)) == {"backbone", "response"}


def test_failed_write_leaves_the_previous_archive(tmp_path, branches, monkeypatch):
    path = tmp_path / "a.h5"
    write(path, branches[0])
    before = path.read_bytes()

    def full(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(cb.ArchiveWriteError) as e:
        write(path, branches[1])
    monkeypatch.undo()
    assert "no space left" in _one_line(e) and "unchanged" in str(e.value)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]  # no temporary left


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None,
                    reason="needs root to mount a tiny tmpfs")
def test_real_full_disk_ends_with_one_line_and_a_readable_file(tmp_path):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "b.h5"
        r = subprocess.run([sys.executable, "-m", "contband.cli", *RUN, "--out", str(out),
                            "--quiet"], capture_output=True, text=True, timeout=300)
        err = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(err) == 1, r.stderr
        assert err[0].startswith("contband: error: cannot write") and "no space" in err[0]
        # the snapshot + the journal hold every point that was written before the disk
        # filled (here the last snapshot failed: the journal still had the whole branch)
        t = cb.load(out)["response"]
        assert len(t) > 0 and t.status in ("RUNNING", "REACHED_END")
        assert not list(mnt.glob(".b.h5.tmp-*"))  # the failed temporary was removed
    finally:
        subprocess.run(["umount", str(mnt)])


# -- readers refuse with one line -------------------------------------------------------
def _make(tmp_path, name, edit):
    p = tmp_path / name
    shutil.copy(tmp_path / "ok.h5", p)
    with h5py.File(p, "r+") as f:
        edit(f)
    return p


def test_readers_refuse_bad_files_with_one_line(tmp_path, branches):
    write(tmp_path / "ok.h5", branches[1])
    (tmp_path / "text.h5").write_text("hello\n")
    (tmp_path / "empty.h5").write_bytes(b"")
    data = (tmp_path / "ok.h5").read_bytes()
    (tmp_path / "trunc.h5").write_bytes(data[: len(data) // 2])
    (tmp_path / "dir.h5").mkdir()
    cases = {
        "text.h5": "not an HDF5 file", "empty.h5": "is empty", "trunc.h5": "truncated",
        "missing.h5": "no such file", "dir.h5": "is a directory",
        _make(tmp_path, "abc.h5", lambda f: f.attrs.__setitem__("format_version", "abc")).name:
            "'abc' is not an integer",
        _make(tmp_path, "v17.h5", lambda f: f.attrs.__setitem__("format_version", 1.7)).name:
            "1.7 is not an integer",
        _make(tmp_path, "v3.h5", lambda f: f.attrs.__setitem__("format_version", 3)).name:
            "format_version 3 (written by a newer contband?)",
        _make(tmp_path, "nov.h5", lambda f: f.attrs.__delitem__("format_version")).name:
            "no format_version",
        _make(tmp_path, "nolab.h5", lambda f: f.__delitem__("branches/response/table/label"))
            .name: "lacks the dataset 'label'",
        _make(tmp_path, "json.h5", lambda f: f["branches/response"].attrs.__setitem__(
            "settings", "{oops")).name: "'settings' of /branches/response is not valid JSON",
    }
    for name, needle in cases.items():
        with pytest.raises(cb.ArchiveError) as e:
            cb.load(tmp_path / name)
        assert needle in _one_line(e), (name, str(e.value))
        assert not isinstance(e.value, (KeyError, ValueError)) or isinstance(
            e.value, cb.ContbandError)
    r = subprocess.run([sys.executable, "-m", "contband.cli", "info",
                        str(tmp_path / "trunc.h5")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "truncated" in r.stderr


def test_version_1_files_are_still_read(tmp_path):
    p = tmp_path / "v1.h5"
    with h5py.File(p, "w") as f:
        f.attrs["format_version"] = 1
        g = f.create_group("branches/bb")
        g["amplitude"], g["F"], g["harmonics"] = [0.1, 0.2], [1.0, 1.1], [4, 4]
        g["lam"], g["s"], g["iterations"], g["det_sign"] = [0.0, 1.0], [0, 1], [2, 3], [1, 1]
        g.create_dataset("label", data=["", "EP"], dtype=h5py.string_dtype())
        g.attrs["status"], g.attrs["settings"] = "REACHED_END", '{"analysis": "backbone"}'
        g.attrs["parameters"] = '{"velocity": 0.5}'
    t = cb.load(p)["bb"]
    assert np.array_equal(t["F"], [1.0, 1.1])
    assert [(i, p.label) for i, p in t.special()] == [(1, "EP")]
    assert t.settings["analysis"] == "backbone" and t.parameters == {"velocity": 0.5}


# -- output checks and the lock ---------------------------------------------------------
def test_check_output_refusals(tmp_path):
    (tmp_path / "d.h5").mkdir()
    (tmp_path / "foreign.h5").write_text("data")
    for path, exc, needle in [
        (tmp_path / "x.txt", cb.PathError, "must end in .h5"),
        (tmp_path / "d.h5", cb.PathError, "is a directory"),
        (tmp_path / "no" / "x.h5", cb.PathError, "does not exist"),
        (tmp_path / "foreign.h5", cb.ArchiveError, "not a contband archive; use --force"),
    ]:
        with pytest.raises(exc) as e:
            check_output(path)
        assert needle in _one_line(e)
    assert check_output(tmp_path / "foreign.h5", force=True)
    assert main(["backbone", "duffing", "--out", str(tmp_path / "foreign.h5")]) == 2
    assert (tmp_path / "foreign.h5").read_text() == "data"


def test_second_writer_refused_before_anything_is_truncated(tmp_path, branches, capsys):
    path = tmp_path / "w.h5"
    write(path, branches[0])
    before = path.read_bytes()
    with ArchiveWriter(path):
        with pytest.raises(cb.ArchiveLockedError) as e:
            write(path, branches[1])
        assert f"pid {os.getpid()}" in _one_line(e)
        r = subprocess.run([sys.executable, "-m", "contband.cli", "backbone", "duffing",
                            "--out", str(path)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stderr.count("\n") == 1
        assert "being written by another process" in r.stderr
        assert path.read_bytes() == before
        assert main(["info", str(path)]) == 0
        assert "being written now" in capsys.readouterr().out
    write(path, branches[1])  # released: the lock is free again, the lock file is gone
    assert not arc.lock_path(path).exists()


def test_refused_input_leaves_an_existing_archive(tmp_path, branches):
    path = tmp_path / "k.h5"
    write(path, branches[0])
    before = path.read_bytes()
    assert main(["backbone", "duffing", "--amplitude", "1:0", "--out", str(path)]) == 2
    assert path.read_bytes() == before and not arc.journal_path(path).exists()


# -- crash safety and resume ------------------------------------------------------------
def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "contband.cli", *args], capture_output=True,
                          text=True, timeout=300, **kw)


def _kill_after(out, n_lines=None, seconds=None, run=RUN):
    """Start the run, SIGKILL it after ``n_lines`` progress lines (or ``seconds``)."""
    proc = subprocess.Popen([sys.executable, "-m", "contband.cli", *run, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen = -1
    try:
        if seconds is not None:
            try:
                proc.wait(seconds)
            except subprocess.TimeoutExpired:
                pass
        else:
            for line in proc.stderr:
                m = PROGRESS.match(line)
                if m:
                    seen = int(m.group(1))
                    if seen >= n_lines:
                        break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    return seen


# the contract's variant is slow: test_archive_kills.py resumes it in-process at every kind
# of restart point; this one kills real processes
@pytest.mark.parametrize("run", [RUN, pytest.param(RUN_TOL, marks=pytest.mark.slow)],
                         ids=["eps2", "tol"])
def test_sigkill_at_random_moments_then_resume_equals_an_uninterrupted_run(tmp_path, run):
    ref = tmp_path / "ref.h5"
    assert _cli(*run, "--out", str(ref), "--quiet").returncode == 0
    want = read(ref).branches["response"]
    # the count changes along the branch (odd counts, the Duffing response being odd:
    # 4 -> 5 -> 4 with eps2, 5 -> 4 with the contract), so resumes cross changes of H
    assert np.count_nonzero(np.diff(want["harmonics"])) >= 1 and len(want.special("LP")) == 2
    rng = random.Random(9)
    kills = [{"n_lines": rng.randint(2, len(want) - 3)} for _ in range(4)]
    kills.append({"seconds": rng.uniform(0.3, 1.5)})  # also during start-up
    for i, how in enumerate(kills):
        out = tmp_path / f"k{i}.h5"
        seen = _kill_after(out, **how, run=run)
        if not out.exists():  # killed before the first point: nothing to keep
            assert seen < 0
            continue
        got = read(out)
        t = got.branches.get("response")
        if t is None:
            continue
        assert t.status == "RUNNING" and got.writer is None
        assert len(t) >= seen + 1  # every point reported finished is in the file
        for k in ("F", "amplitude", "harmonics"):  # and it is the same point
            assert np.array_equal(t[k], want[k][: len(t)]), (i, k)
        r = _cli("info", str(out))
        assert r.returncode == 0 and "interrupted" in r.stdout
        r = _cli("resume", str(out), "--quiet")
        assert r.returncode == 0, r.stderr
        done = read(out)
        assert done.recovered == 0 and not arc.journal_path(out).exists()
        _same_tables(done.branches["response"], want)  # bit for bit (times aside)
        assert "nothing to resume" in _cli("resume", str(out)).stdout


def test_resume_refuses_a_model_it_cannot_import(tmp_path, branches):
    path = tmp_path / "u.h5"
    with ArchiveWriter(path) as w:
        w.expect(cb.backbone, {"system": cb.Duffing(), "amplitude": (0.01, 1.0)})
        br = cb.backbone(cb.Duffing(), (0.01, 1.0), sink=w, max_points=3)
        assert len(br) == 3  # max_points counts every point
    # as if interrupted, and its call pointing at a class nobody can import
    with h5py.File(path, "r+") as f:
        g = f["branches/backbone"]
        g.attrs["status"] = "RUNNING"
        g.attrs["call"] = g.attrs["call"].replace("contband.systems.duffing:Duffing",
                                                  "my_models:MyBand")
    r = _cli("resume", str(path))
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "cannot resume branch 'backbone'" in r.stderr and "my_models" in r.stderr


def test_batch_surface_killed_then_resumed(tmp_path):
    args = ["batch", "duffing", "--parameter", "k3", "--values", "0.5:2", "--count", "6",
            "--amplitude", "0.01:1.5", "--workers", "2"]
    ref = tmp_path / "ref.h5"
    r = _cli(*args, "--out", str(ref))
    assert r.returncode == 0, r.stderr
    want = read(ref).surfaces["backbone_vs_k3"]
    assert [t["status"] for t in want.tasks] == ["done"] * 6
    out = tmp_path / "b.h5"
    proc = subprocess.Popen([sys.executable, "-m", "contband.cli", *args, "--workers", "1",
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        import time
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:  # kill once some but not all tasks are stored
            if out.exists():
                try:
                    s = read(out).surfaces.get("backbone_vs_k3")
                except cb.ArchiveError:
                    s = None
                if s is not None and 1 <= len(s.branches) < 6:
                    break
            time.sleep(0.01)
    finally:
        proc.kill()
        proc.wait()
    got = read(out).surfaces["backbone_vs_k3"]
    n_done = len(got.branches)
    r = _cli("resume", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert f"computed {6 - n_done} task(s); 0 failed" in r.stdout
    s = read(out).surfaces["backbone_vs_k3"]
    assert [t["status"] for t in s.tasks] == ["done"] * 6
    assert np.array_equal(s.values, want.values)
    for name, t in want.branches.items():
        _same_tables(s.branches[name], t)


def test_info_and_plot_cli(tmp_path, branches, capsys):
    path = tmp_path / "i.h5"
    write(path, list(branches))
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "state: complete" in text and "branch 'response': " in text
    assert "LP@" in text and "backbone of string" in text
    assert main(["plot", str(path), "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 5000
    assert main(["plot", str(path), "--y", "nosuch"]) == 2


def test_a_read_branch_has_the_status_of_the_written_one(tmp_path, capsys):
    """``table.status`` is the ``Status`` written (and equals, and prints as, its name)."""
    br = cb.backbone(cb.Duffing(), (0.01, 0.5), max_points=3)
    assert br.status is cb.Status.MAX_POINTS
    write(tmp_path / "s.h5", br)
    t = cb.load(tmp_path / "s.h5")["backbone"]
    assert t.status is cb.Status.MAX_POINTS and t.status is br.status
    assert t.status == "MAX_POINTS" and str(t.status) == "MAX_POINTS"
    assert f"{t.status}" == "MAX_POINTS" and t.status != "REACHED_END"
    assert t.message == br.message and not t.success
    assert {cb.Status.MAX_POINTS: 1}["MAX_POINTS"] == 1  # names and statuses hash alike
    assert cb.Status.named("NO_SUCH_STATUS") == "NO_SUCH_STATUS"  # a newer archive's
    assert main(["info", str(tmp_path / "s.h5")]) == 0
    assert "MAX_POINTS" in capsys.readouterr().out
