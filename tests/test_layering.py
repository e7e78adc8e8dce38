"""Dependencies point one way: continuation imports nothing mechanical; nothing imports up."""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "contband"
# package -> packages it must not import
FORBIDDEN = {
    "_core": ["systems", "discretizations", "continuation", "analyses", "io", "plotting", "cli"],
    "continuation": ["systems", "discretizations", "analyses", "io", "plotting", "cli"],
    "systems": ["discretizations", "continuation", "analyses", "io", "plotting", "cli"],
    "discretizations": ["continuation", "analyses", "io", "plotting", "cli"],
    "analyses": ["io", "plotting", "cli", "execution"],
    "execution": ["systems", "discretizations", "continuation", "analyses", "io", "plotting",
                  "cli"],
}
ONLY_HERE = {"h5py": "io/hdf5.py", "pyfftw": "discretizations/_fft.py",
             "dask": "execution/dask_backend.py", "distributed": "execution/dask_backend.py",
             "matplotlib": "plotting.py"}


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize("pkg", list(FORBIDDEN))
def test_no_upward_imports(pkg):
    for f in (ROOT / pkg).rglob("*.py"):
        for mod in _imports(f):
            for bad in FORBIDDEN[pkg]:
                assert not mod.startswith(f"contband.{bad}"), f"{f} imports {mod}"


def test_heavy_dependencies_live_in_one_module():
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT).as_posix()
        for mod in _imports(f):
            for dep, home in ONLY_HERE.items():
                if mod.split(".")[0] == dep and rel != home:
                    pytest.fail(f"{rel} imports {dep}; only {home} may")


def test_import_loads_no_heavy_dependency():
    """``import contband`` costs numpy, scipy.linalg and scipy.sparse only: h5py, pyfftw
    (and through it dask), matplotlib, scipy.optimize and scipy.fft (with scipy.special) load
    when an archive, an FFT, a plot, a root or a harmonic balance is needed."""
    code = ("import sys, contband; print(' '.join(m for m in ('h5py', 'pyfftw', 'dask', "
            "'distributed', 'matplotlib', 'scipy.optimize', 'scipy.fft', 'scipy.special') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == []
    # the first FFT loads pyfftw, still without dask
    code = ("import sys, numpy as np; from contband.discretizations import _fft; "
            "_fft.rfft(np.ones((64, 2))); print('pyfftw' in sys.modules, 'dask' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["True", "False"]
