"""Dependencies point one way: continuation imports nothing mechanical; nothing imports up."""

import ast
import pathlib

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
