"""Command line: documented errors, HDF5 layout, read-back."""

import contextlib
import io
import subprocess
import sys

import h5py
import numpy as np
import pytest

import contband as cb
from contband.cli import main


@pytest.mark.parametrize("argv, needle", [
    (["backbone", "string", "--set", "velocty=0.5"], "unknown parameter(s) velocty"),
    (["backbone", "string", "--set", "velocity=-1"], "0 <= velocity <= 5"),
    (["backbone", "string", "--set", "velocity"], "NAME=VALUE"),
    (["backbone", "nosuchmodel"], "valid models: duffing, string, band"),
    (["backbone", "duffing", "--amplitude", "1:0"], "amplitude"),
    (["backbone", "duffing", "--amplitude", "abc"], "START:END"),
    (["backbone", "duffing", "--harmonics", "x"], "--harmonics must be 'auto' or an integer"),
    (["response", "duffing"], "no excitation"),
    (["sweep", "duffing", "--parameter", "mass2", "--values", "1:2", "--amplitude", "1"],
     "unknown parameter 'mass2'"),
])
def test_bad_input_is_one_line_error_with_exit_code_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("contband: error:") and needle in err
    assert len(err.splitlines()) == 1


@pytest.fixture(scope="module")
def string_backbone_cli(tmp_path_factory):
    """``contband backbone string`` at V = 0.5, eps2 = 0.1, written and plotted."""
    folder = tmp_path_factory.mktemp("bb")
    out, png = folder / "bb.h5", folder / "bb.png"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["backbone", "string", "--set", "velocity=0.5", "--amplitude", "0:0.01",
                   "--eps2", "0.1", "--out", str(out), "--plot", str(png), "--quiet"])
    return rc, out, png, buf.getvalue()


def test_backbone_cli_writes_documented_hdf5(string_backbone_cli):
    rc, out, png, text = string_backbone_cli
    assert rc == 0 and out.exists() and png.stat().st_size > 1000
    assert "reached the end" in text and "EP" in text
    with h5py.File(out) as f:
        assert f.attrs["format_version"] == 2 and f.attrs["contband_version"] == cb.__version__
        g = f["branches/backbone"]
        n = g["table/amplitude"].shape[0]
        for key in ("amplitude", "frequency", "harmonics", "epsilon2", "F", "velocity"):
            assert g[f"table/{key}"].shape == (n,)
        assert g.attrs["model"] == "string"
        assert np.allclose(g["table/velocity"][()], 0.5)
        assert np.allclose(g["table/F"][()],
                           g["table/frequency"][()] / cb.VacuumString().omega_l0)
        assert g["states/coefficients"].shape[0] == n
    table = cb.load(out)["backbone"]
    assert table["epsilon2"].max() <= 0.1  # the paper's criterion, eps2 = 0.1, holds
    assert table["amplitude"][-1] == pytest.approx(0.01, rel=1e-13)  # measured 0
    assert table.parameters["velocity"] == 0.5
    assert table.settings["analysis"] == "backbone"
    assert [(i, p.label) for i, p in table.special("EP")] == [(n - 1, "EP")]


@pytest.mark.regression
def test_regression_pin_string_backbone_at_the_papers_eps2(string_backbone_cli):
    """docs/theory.md: at eps2 = 0.1 the V = 0.5 backbone stays at H = 4 with eps2 <= 2e-3
    up to A/L = 0.01 (measured 1.9e-3): this code's values. The eps2 of a state is checked
    against its definition in test_epsilon2_definition.py."""
    table = cb.load(string_backbone_cli[1])["backbone"]
    assert np.all(table["harmonics"] == 4) and table["epsilon2"].max() <= 2e-3


def test_load_rejects_foreign_file(tmp_path):
    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = 1
    with pytest.raises(cb.ArchiveFormatError):
        cb.load(p)


def test_console_script_runs_response():
    r = subprocess.run([sys.executable, "-m", "contband.cli", "response", "duffing", "--set",
                        "c=0.1", "--set", "k3=1", "--set", "force=0.1", "--frequency",
                        "0.5:2.5", "--harmonics", "7"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("LP") >= 2 and "F=" in r.stderr  # progress lines on stderr


@pytest.fixture(scope="module")
def fold_curve_cli(tmp_path_factory):
    """``contband response duffing ... --fold-in force``, written and plotted."""
    folder = tmp_path_factory.mktemp("fold")
    out = folder / "fold.h5"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.2",
                   "--frequency", "0.5:2", "--harmonics", "5", "--fold-in", "force",
                   "--fold-values", "0.03:0.4", "--quiet", "--out", str(out), "--plot",
                   str(folder / "r.png")])
    tables = cb.load(out)
    return rc, buf.getvalue(), tables, folder


def test_cli_fold_curve_of_a_response(fold_curve_cli):
    """``response --fold-in force``: the fold curve is traced, passes the cusp and is saved."""
    rc, text, tables, folder = fold_curve_cli
    assert rc == 0 and "CP@" in text
    assert len(tables) == 2 and (folder / "r_fold.png").exists()
    curve = tables[[k for k in tables if k.startswith("fold")][0]]
    assert curve["force"].min() < 0.06 < curve["force"].max()  # the cusp is near 0.0516
    # the cusp is the least force on the curve: the two folds meet there
    (i, _), = curve.special("CP")
    assert curve["force"][i] <= curve["force"].min() * (1 + 1e-9)


@pytest.mark.regression
def test_regression_pin_cusp_of_the_h5_balance(fold_curve_cli):
    """docs/stability.md: the H = 5 cusp at F = 0.0513635, omega = 1.09011 (this code's
    value; the H = 1 cusp is checked against its closed form in test_fold_continuation.py)."""
    tables = fold_curve_cli[2]
    curve = tables[[k for k in tables if k.startswith("fold")][0]]
    (i, _), = curve.special("CP")
    assert curve["force"][i] == pytest.approx(0.0513635021, rel=1e-8)
    assert curve["frequency"][i] == pytest.approx(1.0901095026, rel=1e-8)
