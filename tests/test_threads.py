"""The BLAS/OpenMP thread policy of contband's solves (contband._core.threads)."""

import os

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import contband as cb
from contband._core import threads


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


@pytest.fixture
def no_env(monkeypatch):
    for v in threads.ENV_VARIABLES:
        monkeypatch.delenv(v, raising=False)
        monkeypatch.setitem(threads.USER_ENVIRONMENT, v, None)  # as if started without
    cb.set_threads(None)
    yield
    cb.set_threads(None)


def _threads_inside(**kw) -> set[int]:
    seen = set()
    cb.forced_response(cb.Duffing(c=0.1, force=0.1), (0.5, 1.0), harmonics=5,
                       progress=lambda i, p: seen.update(_blas_threads()), **kw)
    return seen


def test_small_problems_use_one_thread_and_the_limits_are_restored(no_env):
    if not _blas_threads():
        pytest.skip("no BLAS library visible to threadpoolctl")
    with threadpool_limits(2):  # what the user's session had
        before = _blas_threads()
        assert _threads_inside() == {1}
        assert _blas_threads() == before


def test_environment_variables_leave_the_pools_alone(no_env, monkeypatch):
    if not _blas_threads():
        pytest.skip("no BLAS library visible to threadpoolctl")
    monkeypatch.setitem(threads.USER_ENVIRONMENT, "OPENBLAS_NUM_THREADS", "2")
    with threadpool_limits(2):
        assert threads.planned_threads(10, False) is None
        assert _threads_inside() == {2}


def test_explicit_setting_wins_over_the_environment(no_env, monkeypatch):
    if not _blas_threads():
        pytest.skip("no BLAS library visible to threadpoolctl")
    monkeypatch.setitem(threads.USER_ENVIRONMENT, "OMP_NUM_THREADS", "2")
    cb.set_threads(1)
    assert cb.get_threads() == 1
    with threadpool_limits(2):
        assert _threads_inside() == {1}
    with cb.limit_threads(2):  # a worker's share, for one block
        assert cb.get_threads() == 2 and _blas_threads() == {2}
        assert _threads_inside() == {2}
    assert cb.get_threads() == 1


def test_variables_set_after_import_leave_the_policy_on(no_env, monkeypatch):
    """Dask's local cluster sets OMP/OPENBLAS/MKL_NUM_THREADS=1 in the client process for
    its workers; that must not hand the (already started) pools over to the user."""
    if not _blas_threads():
        pytest.skip("no BLAS library visible to threadpoolctl")
    for v in threads.ENV_VARIABLES:
        monkeypatch.setenv(v, "1")
    assert not threads.user_controls_threads()
    with threadpool_limits(2):
        assert _threads_inside() == {1}
    # the user's own setting at start-up is read at import, in a fresh process
    import subprocess
    import sys
    code = "from contband._core import threads; print(threads.user_controls_threads())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "OMP_NUM_THREADS": "2"}, check=True)
    assert out.stdout.strip() == "True"


def test_the_automatic_count_is_one_thread_at_every_size_whatever_the_load(no_env):
    # the bits of OpenBLAS's LUs and products depend on the thread count: a count read
    # from the load made the results depend on it
    for size in (10, 2000, 10**6):
        for sparse in (False, True):
            assert threads.automatic_threads(size, sparse) == 1
            assert threads.planned_threads(size, sparse) == 1
    assert 1 <= threads.available_cores()


def test_nested_analyses_follow_the_inner_size(no_env):
    with threads.solving(0, False) as outer:
        assert outer.threads == 1
        with threads.solving(10, False) as inner:
            assert inner is outer and outer.size == (10, False)
        assert outer.size == (0, False)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_thread_counts(bad, no_env):
    with pytest.raises(cb.ParameterError, match="threads must be an integer"):
        cb.set_threads(bad)


def test_cli_threads_option(no_env, capsys):
    from contband.cli import main

    assert main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.1",
                 "--frequency", "0.5:1", "--harmonics", "5", "--quiet", "--threads", "1"]) == 0
    assert "accuracy:" in capsys.readouterr().out
    assert main(["response", "duffing", "--set", "force=0.1", "--frequency", "0.5:1",
                 "--quiet", "--threads", "0"]) == 2
    assert "--threads: must be an integer >= 1" in capsys.readouterr().err
    assert np.isfinite(threads.available_cores())


def test_linear_algebra_outside_the_analyses_follows_the_policy(no_env, monkeypatch):
    """Linear modes, Floquet multipliers, the fluid's modes and the rotating wave run
    dense eigenproblems outside any continuation: one thread there too (two threads on a
    loaded 2-core machine made a linear-mode test 5.4 times slower: 168 s against 31 s at
    load 11), and the user's setting is back afterwards."""
    if not _blas_threads():
        pytest.skip("no BLAS library visible to threadpoolctl")
    import scipy.linalg as sla

    from contband.analyses.stability import floquet
    from contband.systems import linear as lin
    from contband.systems.fluid import band as band_module

    seen = []
    real_eig, real_eigh = sla.eig, sla.eigh

    def eig(*a, **k):
        seen.append(_blas_threads())
        return real_eig(*a, **k)

    def eigh(*a, **k):
        seen.append(_blas_threads())
        return real_eigh(*a, **k)

    monkeypatch.setattr(lin.sla, "eig", eig)
    monkeypatch.setattr(band_module.sla, "eigh", eigh)
    with threadpool_limits(2):  # what the user's session had
        before = _blas_threads()
        cb.VacuumString(velocity=0.5).linear_mode(1)
        band_module._modes.cache_clear()
        band = cb.BandInAir(formulation="modal", mesh_level=0, n_elements=6)
        band.coupled_linear_mode(1)
        hb = cb.HarmonicBalance(cb.Duffing(c=0.1, force=0.1), 3)
        x = np.zeros(hb.size)
        x[1] = 0.1
        floquet(hb, x, 1.0)
        assert _blas_threads() == before
    assert len(seen) >= 3 and all(s == {1} for s in seen)
