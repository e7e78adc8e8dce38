"""A hard kill at every write of an archive, and a resume from each kind of restart point.

A SIGKILL leaves the files as they are between two writes. So one run whose writes (each
journal append, each replacement of the HDF5 file, the removal of the journal) are
followed by a copy of the files on disk gives every state a kill can leave. Each copy
must read back with every record the journal had received (an independent count of the
records, not the archive's replay), and resuming it must give the uninterrupted branch
bit for bit -- in particular from points where the step size changes, where the harmonic
count changes, and next to located special points.
"""

import shutil

import numpy as np
import pytest

import contband as cb
from contband.io import archive as arc
from contband.io import journal as jr
from contband.io.archive import ArchiveWriter, read
from contband.io.resume import resume

#: A forced Duffing response whose harmonic count rises (4 -> 6 at point 14) and falls
#: (-> 5 at 44), with an amplitude maximum and two folds (24, 25, 42), stability, a step
#: size that grows and is capped; it stops at max_points (status MAX_POINTS).
CALL = dict(system=cb.Duffing(c=0.05, k3=1.0, force=0.3), frequency=(0.5, 3.0),
            harmonics="auto", eps2=1e-3, stability=True, max_points=46)
#: Its first 16 points (the harmonic count rises at point 14): every kind of record.
SHORT = dict(CALL, max_points=16)
#: The same under the default accuracy contract: extrapolated estimates (the control's
#: state after each point matters), re-solves every 10th point, H 6 -> 5 at point 46.
CALL_TOL = dict(CALL, eps2=None, max_points=50)


def _same_points(a, b, n=None, skip=("elapsed",)):
    """Tables ``a`` and ``b`` agree bit for bit on their first ``n`` points."""
    n = len(b) if n is None else n
    assert a.labels[:n] == b.labels[:n]
    if n == 0:
        return
    for k in b.columns:
        if k in skip:
            continue
        if k not in a.columns:  # a column only later points have (e.g. of located points)
            assert np.isnan(b[k][:n]).all(), k
            continue
        assert np.array_equal(a[k][:n], b[k][:n], equal_nan=True), k
    for k in ("u", "tangent", "coefficients", "multipliers"):
        for p, q in zip(a.record.points[:n], b.record.points[:n]):
            assert (p[k] is None) == (q[k] is None), k
            assert p[k] is None or np.array_equal(p[k], q[k]), k


class _Recorder:
    """Copies the archive's files after each write: the states a SIGKILL can leave."""

    def __init__(self, monkeypatch, path, folder):
        self.path, self.folder = path, folder
        self.records = []  # journal records appended so far, in order
        self.states = []  # (copy of the archive, number of records journaled then)
        self.snapshots = 0  # replacements of the HDF5 file
        real_append, real_replace = jr.Journal.append, arc.replace_atomically
        real_drop = arc.drop_journal

        def append(journal, rec):
            out = real_append(journal, rec)
            self.records.append(rec)
            self._copy()
            return out

        def replace(path, data, *args, **kwargs):
            real_replace(path, data, *args, **kwargs)
            self.snapshots += 1
            self._copy()

        def drop(path):
            real_drop(path)
            self._copy()

        monkeypatch.setattr(jr.Journal, "append", append)
        monkeypatch.setattr(arc, "replace_atomically", replace)
        monkeypatch.setattr(arc, "drop_journal", drop)

    def _copy(self):
        where = self.folder / f"kill{len(self.states):03d}.h5"
        for src, dst in ((self.path, where),
                         (arc.journal_path(self.path), arc.journal_path(where))):
            if src.exists():
                shutil.copyfile(src, dst)
        self.states.append((where, len(self.records)))


def _expected(records, name):
    """Points and status of branch ``name`` after ``records`` (read off the records)."""
    n, status, started = 0, "RUNNING", False
    for rec in records:
        if rec.get("b") != name:
            continue
        t = rec["t"]
        if t == "start":
            n, status, started = 0, "RUNNING", True
        elif t == "point":
            n += 1
        elif t == "rewind":
            n = rec["n"]
        elif t == "end" and "status" in rec["attrs"]:
            status = rec["attrs"]["status"]
    return started, n, status


def _uninterrupted(path, call):
    with ArchiveWriter(path) as w:
        w.expect(cb.forced_response, dict(call))
        w.close([cb.forced_response(**call, sink=w)])
    table = read(path).branches["response"]
    assert table.status == "MAX_POINTS" and len(table) == call["max_points"]
    return table


@pytest.fixture(scope="module", params=["eps2", "tol"])
def reference(request, tmp_path_factory):
    """The uninterrupted run, archived without interference: its call and table."""
    call = CALL if request.param == "eps2" else CALL_TOL
    table = _uninterrupted(tmp_path_factory.mktemp("ref") / "ref.h5", call)
    assert len(set(table["harmonics"])) >= 2 and len(table.special("LP")) == 2
    if request.param == "tol":
        assert np.nansum(table["error_extrapolated"]) > 0
    return call, table


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    table = _uninterrupted(tmp_path_factory.mktemp("short") / "short.h5", SHORT)
    assert len(set(table["harmonics"])) == 2
    return table


def _killed_states(monkeypatch, folder, interval, call=CALL):
    path = folder / "run.h5"
    rec = _Recorder(monkeypatch, path, folder)
    with ArchiveWriter(path, snapshot_interval=interval) as w:
        if not interval:  # a snapshot after every record (not spaced by their cost)
            snapshot = w._snapshot

            def every(final=False):
                snapshot(final)
                w._cost = 0.0

            monkeypatch.setattr(w, "_snapshot", every)
        w.expect(cb.forced_response, dict(call))
        w.close([cb.forced_response(**call, sink=w)])
    monkeypatch.undo()
    return rec


@pytest.mark.parametrize("interval", [0.0, 1e9], ids=["snapshot-every-record", "journal-only"])
def test_a_kill_at_any_write_keeps_every_journaled_record(tmp_path, monkeypatch, short,
                                                          interval):
    rec = _killed_states(monkeypatch, tmp_path, interval, SHORT)
    # journal-only: the first and the final snapshot; else one after every record
    assert rec.snapshots == (2 if interval else len(rec.records) + 1)
    assert len(rec.states) == len(rec.records) + rec.snapshots + 1  # + the journal's removal
    for where, n_records in rec.states:
        started, n, status = _expected(rec.records[:n_records], "response")
        if not where.exists():  # killed before the first snapshot: nothing to read
            assert not started
            continue
        got = read(where).branches.get("response")
        if not started:
            assert got is None
            continue
        assert got is not None and len(got) == n, (where.name, n)
        assert got.status == status, where.name
        _same_points(got, short, n)
    # the last state is the finished archive, without its journal
    last = rec.states[-1][0]
    assert not arc.journal_path(last).exists() and read(last).recovered == 0
    _same_points(read(last).branches["response"], short)


def _restart_index(table, n):
    """The point a resume of the first ``n`` stored points continues from."""
    labels = table.labels
    return max(i for i in range(n) if not labels[i])


def test_resume_after_a_kill_at_each_kind_of_restart_point(tmp_path, monkeypatch, reference):
    call, reference = reference
    rec = _killed_states(monkeypatch, tmp_path, 1e9, call)
    ds, h, labels = reference["ds"], reference["harmonics"], reference.labels
    n_ref = len(reference)
    # kills right after point i was journaled, for each kind of point i
    after_point = {}
    for where, n_records in rec.states:
        started, n, status = _expected(rec.records[:n_records], "response")
        if started and status == "RUNNING" and n >= 2 and n not in after_point:
            after_point[n] = where
    kinds = {
        "step changes": [i for i in range(1, n_ref - 1) if ds[i + 1] != ds[i]
                         and not labels[i] and h[i + 1] == h[i] and not labels[i + 1]],
        "step constant": [i for i in range(1, n_ref - 1) if ds[i + 1] == ds[i]
                          and not labels[i] and h[i + 1] == h[i] and not labels[i + 1]],
        "harmonics change": [i for i in range(1, n_ref - 1) if h[i] != h[i - 1]],
        "before a located point": [i for i in range(1, n_ref - 1) if labels[i + 1]],
        "at a located point": [i for i in range(1, n_ref - 1) if labels[i]],
    }
    chosen = []
    for kind, idx in kinds.items():
        assert idx, f"the reference run has no restart of the kind '{kind}'"
        chosen.append(idx[len(idx) // 2])
    for i in sorted(set(chosen)):
        where = after_point[i + 1]  # points 0..i stored
        start = _restart_index(reference, i + 1)
        out = resume(where)
        assert out["written"] and len(out["branches"]) == 1, where.name
        done = read(where)
        assert done.recovered == 0 and not arc.journal_path(where).exists()
        got = done.branches["response"]
        assert len(got) == n_ref and got.status == "MAX_POINTS", (i, start)
        _same_points(got, reference)
