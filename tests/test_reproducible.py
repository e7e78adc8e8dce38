"""The same call gives the same bits: in a fresh process, after other work, as a task.

Differences of 1e-16 change step decisions, so a branch must not depend on anything but
its arguments: not on what ran before in the process (the fluid's growing reduced bases
are per run, contband._core.scope), the worker a task landed on, ARPACK's random start
vector, FFTW's wisdom, or a thread count read from the load.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

#: Digests of three branches: Duffing (FFT path only), the band in air decomposed (the
#: certified reduced basis) and modal with truncated modes (ARPACK, the modal basis).
#: ``warm``: other branches on the same fluid first, in the same process; ``tasks``: the
#: decomposed branch as one of three tasks on two workers (it lands on either).
SCRIPT = r"""
import hashlib, json, sys
import numpy as np
import contband as cb
from contband.execution import Task, run_tasks
from contband.systems.fluid.band import BandInAir

def digest(branch):
    h = hashlib.sha256(str(len(branch.points)).encode())
    for p in branch.points:
        for a in (p.u, p.tangent, np.array([p.lam, p.ds])):
            if a is not None:
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        h.update((p.label or "-").encode())
    return h.hexdigest()

def band(v, **kw):
    system = BandInAir(velocity=v, mesh_level=0, n_elements=6, radiation="all", **kw)
    return cb.backbone(system, (0.0, 0.006), harmonics=3,
                       step=cb.StepOptions(ds=0.3, ds_min=1e-6, ds_max=1.0))

def duffing():
    return cb.backbone(cb.Duffing(), (0.0, 1.0))

if __name__ == "__main__":  # the workers import this file again
    out = {}
    if sys.argv[1] == "warm":
        band(0.8), band(0.8, formulation="modal", n_modes=12)
    if sys.argv[1] == "tasks":
        tasks = [Task(band, dict(v=0.8), "warm"), Task(duffing, {}, "duffing"),
                 Task(band, dict(v=0.5), "decomposed")]
        out["decomposed"] = digest(run_tasks(tasks, workers=2)[2])
    out.setdefault("duffing", digest(duffing()))
    out.setdefault("decomposed", digest(band(0.5)))
    out.setdefault("modal", digest(band(0.5, formulation="modal", n_modes=12)))
    print(json.dumps(out))
"""


def _digests(script, mode: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, str(script), mode], capture_output=True,
                         text=True, timeout=600, env=env, cwd=script.parent)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_two_fresh_processes_after_other_work_and_as_tasks_give_the_same_bits(tmp_path):
    script = tmp_path / "branches.py"
    script.write_text(SCRIPT)
    fresh = _digests(script, "fresh")
    assert _digests(script, "fresh") == fresh
    # before the reduced bases were per run, both differed from the fresh process
    # (decomposed and modal: another basis, other rounding)
    assert _digests(script, "warm") == fresh
    assert _digests(script, "tasks") == fresh


def test_fluid_modes_do_not_depend_on_earlier_arpack_calls():
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from contband.systems.fluid import domain
    from contband.systems.fluid.band import BandInAir

    key = BandInAir(mesh_level=0, n_elements=6)._key
    domain.fluid_modes.cache_clear()
    theta, phi = domain.fluid_modes(key, 12)
    a = sp.diags(np.arange(1.0, 101.0)).tocsc()
    spla.eigsh(a, k=3, sigma=0.5)  # moves ARPACK's own random generator on
    domain.fluid_modes.cache_clear()
    theta2, phi2 = domain.fluid_modes(key, 12)
    assert np.array_equal(theta, theta2) and np.array_equal(phi, phi2)


def test_fft_plans_ignore_the_wisdom_of_the_process():
    pytest.importorskip("pyfftw")
    import pyfftw.builders

    from contband._core import scope
    from contband.discretizations import _fft

    x = np.random.default_rng(0).standard_normal((128, 50))
    _fft._thread_plans.cache_clear()
    before = _fft.rfft(x)
    # someone in the process plans the same shape by timing (FFTW_PATIENT; on this machine
    # it picks another algorithm: an estimated plan that used its wisdom differed, 9e-15)
    pyfftw.builders.rfft(pyfftw.empty_aligned((128, 50)), axis=0, threads=1,
                         planner_effort="FFTW_PATIENT", avoid_copy=False)
    wisdom = [set(w.splitlines()) for w in pyfftw.export_wisdom()]
    _fft._thread_plans.cache_clear()
    with scope.run(fresh=True):  # the next analysis (the wisdom is looked at once per run)
        assert np.array_equal(_fft.rfft(x), before)
    assert [set(w.splitlines()) for w in pyfftw.export_wisdom()] == wisdom  # left as it was
    pyfftw.forget_wisdom()
