"""The documentation site builds without a single warning (``sphinx-build -W``)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_sphinx_site_builds_without_warnings(tmp_path):
    pytest.importorskip("sphinx")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"),
                        str(tmp_path / "html")],
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr[-3000:]
    html = tmp_path / "html"
    for page in ("index", "theory", "tutorial", "fluid", "stability", "cli", "studies", "api"):
        assert (html / f"{page}.html").stat().st_size > 5000, page
    api = (html / "api.html").read_text()
    # numpydoc sections of the entry points, and every figure of the studies page
    assert "contband.analyses.backbone.backbone" in api and ">Parameters<" in api
    assert (html / "studies.html").read_text().count("<img") == 2
