"""Execution layer: task order, failures kept, retries, same bits on every executor."""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import contband as cb
from contband.execution import Failure, Task, run_tasks


def _flaky(path, value):
    """Fails on its first call (a marker file remembers), then returns ``value``."""
    if not os.path.exists(path):
        open(path, "w").close()
        raise RuntimeError("transient failure")
    return value


def _double(x):
    return 2 * x


def _die(value):
    os._exit(3)  # a worker process that dies (segfault, OOM killer)


def _warns(x):
    import logging
    import warnings

    logging.getLogger("contband").warning("step %d rejected", x)
    warnings.warn(f"value {x} is odd", cb.ContbandWarning, stacklevel=1)
    return 2 * x


def _tasks(n=4):
    return [Task(cb.backbone, {"system": cb.Duffing(k3=k), "amplitude": (0.01, 1.0),
                               "harmonics": "auto", "eps2": 1e-4}, name=f"k3={k:g}")
            for k in np.linspace(0.5, 2.0, n)]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert len(x) == len(y) and x.status == y.status
        for p, q in zip(x.points, y.points):
            assert np.array_equal(p.u, q.u) and np.array_equal(p.tangent, q.tangent)
            assert p.lam == q.lam and p.label == q.label


def test_results_in_task_order_identical_on_every_executor():
    tasks = _tasks()
    here = run_tasks(tasks)
    assert [len(b) > 5 and b.success for b in here] == [True] * 4
    assert not any(b.context for b in here)  # run-time context dropped
    _same(here, run_tasks(tasks, workers=2))
    with ThreadPoolExecutor(2) as pool:
        _same(here, run_tasks(tasks, executor=pool))
    seen = []
    run_tasks(tasks, workers=2, on_result=lambda i, t, r: seen.append((i, t.name, r.success)))
    assert sorted(seen) == [(i, t.name, True) for i, t in enumerate(tasks)]


def test_failures_are_recorded_never_lost_and_retried(tmp_path):
    bad = Task(cb.backbone, {"system": cb.Duffing(), "amplitude": (1.0, 0.5)}, name="bad")
    flaky = Task(_flaky, {"path": str(tmp_path / "once"), "value": 7}, name="flaky")
    out = run_tasks([bad, flaky], workers=2, retries=1)
    assert isinstance(out[0], Failure) and out[0].attempts == 2
    assert out[0].error.startswith("ParameterError: amplitude must")
    assert out[1] == 7
    (tmp_path / "once").unlink()
    assert isinstance(run_tasks([flaky], retries=0)[0], Failure)


def test_a_dead_worker_is_retried_then_recorded():
    out = run_tasks([Task(_die, {"value": 1}, name="dies"), Task(_double, {"x": 1}, name="ok")],
                    workers=2, retries=1)
    assert isinstance(out[0], Failure) and "worker process died" in out[0].error
    assert out[1] == 2


def test_tasks_that_die_with_a_killer_are_not_charged():
    # the pool breaks with every task in it; the culprit is found by running the suspects
    # alone, so the innocent ones succeed whatever the timing (measured: always)
    tasks = [Task(_die, {"value": 1}, name="dies")] + [
        Task(_double, {"x": x}, name=f"ok{x}") for x in range(1, 6)]
    out = run_tasks(tasks, workers=2, retries=1)
    assert isinstance(out[0], Failure) and out[0].attempts == 2
    assert out[1:] == [2, 4, 6, 8, 10]


def test_bad_tasks_are_refused():
    with pytest.raises(cb.ParameterError, match="unique"):
        run_tasks([Task(_double, {"x": 1}, name="a"), Task(_double, {"x": 2}, name="a")])
    with pytest.raises(cb.ParameterError, match="workers"):
        run_tasks([Task(_double, {"x": 1})], workers=0)


def test_dask_local_cluster_on_loopback_gives_the_same_bits():
    pytest.importorskip("distributed")
    from contband.execution import dask_client

    tasks = _tasks(3)
    here = run_tasks(tasks)
    environment = dict(os.environ)
    with dask_client(workers=2) as client:
        addr = client.scheduler.address
        assert addr.startswith("tcp://127.0.0.1:")
        _same(here, run_tasks(tasks, executor=client))
        out = run_tasks([Task(cb.backbone, {"system": cb.Duffing(), "amplitude": (1.0, 0.5)},
                              name="bad")], executor=client, retries=0)
        assert isinstance(out[0], Failure) and "ParameterError" in out[0].error
    # the nannies set OMP_NUM_THREADS=1 etc. here for their workers: restored on exit
    assert dict(os.environ) == environment


@pytest.mark.slow
def test_batch_cli_dask_and_processes_agree(tmp_path):
    pytest.importorskip("distributed")
    from contband.cli import main
    from contband.io.archive import read

    args = ["batch", "duffing", "--parameter", "k3", "--values", "0.5:2", "--count", "3",
            "--amplitude", "0.01:1"]
    assert main(args + ["--out", str(tmp_path / "p.h5"), "--workers", "2"]) == 0
    assert main(args + ["--out", str(tmp_path / "d.h5"), "--executor", "dask",
                        "--workers", "2"]) == 0
    a = read(tmp_path / "p.h5").surfaces["backbone_vs_k3"]
    b = read(tmp_path / "d.h5").surfaces["backbone_vs_k3"]
    for name, t in a.branches.items():
        for k in t.columns:
            if k != "elapsed":
                assert np.array_equal(t[k], b.branches[name][k], equal_nan=True)
        assert np.array_equal(t.coefficients, b.branches[name].coefficients)


def _load(rel):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / rel
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_parallel_benchmark_smoke():
    bench = _load("studies/benchmarks/bench_parallel.py")
    r = bench.main(**bench.SMOKE)
    assert r["success"] and r["bits 2 workers"] and r["speedup"] > 0


@pytest.mark.slow
def test_kill_experiment_smoke():
    exp = _load("studies/benchmarks/archive_kill_experiment.py")
    out = exp.main(trials=1)
    assert out["journal"] == (1, 1, 1)  # contband's writer: readable by plain h5py
    assert out["swmr"][1] == 0  # a killed SWMR writer's file needs swmr=True


@pytest.mark.parametrize("workers", [1, 2])
def test_warnings_of_a_task_reach_the_client_named_by_the_task(workers, caplog):
    """Workers' log records and warnings are re-emitted in the client, not on the
    workers' stderr, the same whether the task ran here or in a worker process."""
    import warnings

    caplog.set_level("WARNING", logger="contband")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = run_tasks([Task(_warns, {"x": i}, name=f"t{i}") for i in (1, 3)],
                        workers=workers)
    assert out == [2, 6]
    assert sorted(r.getMessage() for r in caplog.records) == ["t1: step 1 rejected",
                                                               "t3: step 3 rejected"]
    assert sorted(str(w.message) for w in caught) == ["t1: value 1 is odd",
                                                      "t3: value 3 is odd"]
    assert all(issubclass(w.category, cb.ContbandWarning) for w in caught)
