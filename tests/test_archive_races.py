"""A reader racing a writer that swaps in a new journal (contband.io.replay.state_of).

A writer that begins a journal (a run's first change, a resume folding the journal of a
killed run into the file) replaces the snapshot, then truncates the journal and writes the
new id. A reader in between holds a snapshot and a journal of two generations. The
interleavings are made deterministic by running the writer's swap from inside the
reader's own calls (no sleeps).
"""

import logging

import pytest

import contband as cb
from contband.io import hdf5, journal, replay
from contband.io.archive import ArchiveWriter, journal_path
from contband.io.replay import count_points, state_of

CALL = dict(system=cb.Duffing(c=0.05, k3=1.0, force=0.3), frequency=(0.5, 3.0),
            harmonics=5, max_points=12)


@pytest.fixture
def killed(tmp_path):
    """An archive whose run was killed: an early snapshot, every point in the journal."""
    path = tmp_path / "run.h5"
    w = ArchiveWriter(path, snapshot_interval=1e9)
    w.expect(cb.forced_response, dict(CALL))
    cb.forced_response(**CALL, sink=w)
    w._release()  # what a SIGKILL leaves: no final snapshot, the journal kept
    snapshot = hdf5.decode(path)
    assert count_points(snapshot) == 0 and journal_path(path).exists()
    return path


@pytest.fixture
def no_pause(monkeypatch):
    pauses = []
    monkeypatch.setattr(replay, "_pause", pauses.append)
    return pauses


def _resume_writer(path, opened):
    """Open the resuming writer once: it folds the journal in and swaps in a new one."""
    if not opened:
        opened.append(None)  # the writer's own reads of the file pass through
        opened[0] = ArchiveWriter(path, resume=True)


def _close(opened):
    for w in opened:
        if w is not None:
            w.__exit__(None, None, None)


def test_a_swap_between_snapshot_and_journal_is_read_again(killed, monkeypatch, no_pause,
                                                           caplog):
    want = count_points(state_of(killed)[0])
    assert want == CALL["max_points"]
    real, opened = hdf5.decode, []

    def decode(path):  # the reader has its (old) snapshot; then the resume swaps
        state = real(path)
        _resume_writer(killed, opened)
        return state

    monkeypatch.setattr(hdf5, "decode", decode)
    with caplog.at_level(logging.WARNING, logger="contband"):
        state, _ = state_of(killed)
    _close(opened)
    assert count_points(state) == want
    assert "ignored" not in caplog.text
    assert len(no_pause) == 1  # read twice: the old generation, then the new one


def test_a_journal_truncated_while_it_is_read_is_read_again(killed, monkeypatch, no_pause,
                                                             caplog):
    want = count_points(state_of(killed)[0])
    real, opened = journal.records, []

    def records(path, start=0):  # the swap comes after the first replayed record
        for i, item in enumerate(real(path, start)):
            yield item
            if start and i == 0:
                _resume_writer(killed, opened)

    monkeypatch.setattr(journal, "records", records)
    with caplog.at_level(logging.WARNING, logger="contband"):
        state, _ = state_of(killed)
    _close(opened)
    assert opened and count_points(state) == want
    assert "ignored" not in caplog.text


def test_a_journal_that_never_matches_is_ignored_after_a_bounded_number_of_reads(
        killed, tmp_path, monkeypatch, no_pause, caplog):
    other = tmp_path / "other.h5"  # another run's journal put beside this archive
    w = ArchiveWriter(other, snapshot_interval=1e9)
    w.expect(cb.forced_response, dict(CALL))
    cb.forced_response(**dict(CALL, max_points=3), sink=w)
    w._release()
    journal_path(other).replace(journal_path(killed))
    reads = []
    real = hdf5.decode
    monkeypatch.setattr(hdf5, "decode", lambda p: reads.append(p) or real(p))
    with caplog.at_level(logging.WARNING, logger="contband"):
        state, n = state_of(killed)
    assert n == 0 and count_points(state) == 0  # the snapshot alone
    assert caplog.text.count("does not belong to") == 1
    assert len(no_pause) == replay.READ_ATTEMPTS - 1
    assert len(reads) == replay.READ_ATTEMPTS + 1  # each attempt, then the snapshot kept


def test_a_journal_deleted_by_the_final_snapshot_meanwhile_is_read_again(killed,
                                                                         monkeypatch,
                                                                         no_pause):
    want = count_points(state_of(killed)[0])
    real, opened = hdf5.decode, []

    def decode(path):  # the resume ends before the reader gets to the journal
        state = real(path)
        if not opened:
            _resume_writer(killed, opened)
            opened[0].close([])
        return state

    monkeypatch.setattr(hdf5, "decode", decode)
    state, _ = state_of(killed)
    assert not journal_path(killed).exists()
    assert count_points(state) == want
