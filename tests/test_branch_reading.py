"""One way to read a branch: in memory (Branch) and from an archive (cb.load's tables)."""

import warnings

import numpy as np
import pytest

import contband as cb
from contband.continuation.branch import ColumnError


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A forced Duffing response with folds, and the same branch read back from a file."""
    branch = cb.forced_response(cb.Duffing(c=0.1, force=0.1), (0.5, 1.5), harmonics=3)
    path = tmp_path_factory.mktemp("read") / "r.h5"
    cb.write(path, branch)
    return branch, cb.load(path)[branch.name]


def test_special_gives_the_same_indices_and_points(pair):
    branch, table = pair
    a, b = branch.special(), table.special()
    assert [(i, p.label) for i, p in a] == [(i, p.label) for i, p in b]
    assert {p.label for _, p in a} >= {"LP", "AM", "EP"}
    for (_, p), (_, q) in zip(a, b):
        assert isinstance(q, cb.Point)
        assert q.lam == p.lam and q.s == p.s and q.iterations == p.iterations
        assert q.data["amplitude"] == p.data["amplitude"]
        assert np.array_equal(q.u, p.u) and np.array_equal(q.tangent, p.tangent)
        assert np.array_equal(q.coefficients, p.coefficients)
    assert [i for i, _ in branch.special("LP")] == [i for i, _ in table.special("LP")]


def test_columns_read_the_same_both_ways(pair):
    branch, table = pair
    for key in ("amplitude", "frequency", "omega", "harmonics", "epsilon2", "lam", "s", "ds",
                "iterations", "det_sign", "label"):
        for x in (branch[key], branch.column(key), table[key], table.column(key)):
            ref = branch.column(key)
            assert np.array_equal(x, ref, equal_nan=ref.dtype.kind == "f"), key
    assert branch.labels == table.labels and len(branch) == len(table) == len(table.points)
    assert np.array_equal(branch.lam, table.lam)
    for t in (branch, table):
        with pytest.raises(ColumnError, match="no column 'nope'; its columns: .*amplitude"):
            t["nope"]
        with pytest.raises(KeyError):  # what a table raised before
            t.column("nope")
        with pytest.raises(cb.ParameterError, match="named by a string"):
            t.column(3)


def test_fourier_state_and_time_history_read_the_same_both_ways(pair):
    branch, table = pair
    for p, q in zip(branch.points, table.points):
        assert np.array_equal(p.coefficients, q.coefficients)
        assert np.array_equal(p.coefficients, p.data["_x"])  # the stored array, public
    assert p.coefficients.shape == (2 * 3 + 1, 1)
    assert np.array_equal(branch.coefficients, table.coefficients)
    t1, y1 = cb.time_history(branch.points[7], 0, n_samples=32)
    t2, y2 = cb.time_history(table.points[7], 0, n_samples=32)
    assert np.array_equal(t1, t2) and np.array_equal(y1, y2)
    # the time history is the Fourier series: its peak is the stored amplitude
    _, y = cb.time_history(table.points[7], 0, n_samples=4096)
    assert np.max(np.abs(y)) == pytest.approx(table["amplitude"][7], rel=1e-5)
    assert np.array_equal(cb.amplitude(branch, 0), cb.amplitude(table, 0))
    assert np.allclose(cb.amplitude(table, 0), table["amplitude"], rtol=1e-12, atol=0)
    assert np.array_equal(table.to_branch().column("amplitude"), branch["amplitude"])


def test_a_table_point_still_reads_as_its_label_with_a_warning(pair):
    """special() of a table gave (i, label) before; code that compares or prints the label
    keeps working, with a DeprecationWarning."""
    _, table = pair
    (i, p), = table.special("AM")
    with pytest.warns(DeprecationWarning, match="use point.label"):
        assert p == "AM"
    with pytest.warns(DeprecationWarning):
        assert f"{p}@{i}" == f"AM@{i}"
    with pytest.warns(DeprecationWarning):
        assert str(p) == "AM"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert p.label == "AM" and p != table.special("AM")[0][1]  # fresh point objects


def test_branch_without_states_reads_without_them(tmp_path):
    branch = cb.forced_response(cb.Duffing(c=0.1, force=0.1), (0.9, 1.1), harmonics=1,
                                max_points=6)
    for p in branch.points:
        p.u = p.tangent = None  # archived without continuation states (no resume)
    cb.write(tmp_path / "n.h5", branch)
    table = cb.load(tmp_path / "n.h5")[branch.name]
    assert all(p.u is None and p.tangent is None for p in table.points)
    assert [(i, p.label) for i, p in table.special()] == \
        [(i, p.label) for i, p in branch.special()]
    assert table.points[-1].coefficients.shape == (3, 1)
    with pytest.raises(cb.ArchiveFormatError, match="no stored states"):
        table.to_branch()


def test_moved_archive_names_still_import_with_a_warning():
    from contband.io import archive, resume, tasks

    with pytest.warns(DeprecationWarning, match="moved to contband.io.tasks"):
        assert archive.surface_runner is tasks.surface_runner
    with pytest.warns(DeprecationWarning, match="moved to contband.io.resume"):
        assert archive.ResumeState is resume.ResumeState
    with pytest.raises(AttributeError):
        archive.no_such_name  # noqa: B018
