"""Command line: documented errors, HDF5 layout, read-back."""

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


def test_backbone_cli_writes_documented_hdf5(tmp_path, capsys):
    out, png = tmp_path / "bb.h5", tmp_path / "bb.png"
    rc = main(["backbone", "string", "--set", "velocity=0.5", "--amplitude", "0:0.01", "--eps2",
               "0.1",
               "--out", str(out), "--plot", str(png), "--quiet"])
    assert rc == 0 and out.exists() and png.stat().st_size > 1000
    text = capsys.readouterr().out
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
    # docs/theory.md: at the paper's eps2 = 0.1 the V = 0.5 backbone stays at H = 4 with
    # eps2 <= 2e-3 up to A/L = 0.01 (measured 1.9e-3)
    assert np.all(table["harmonics"] == 4) and table["epsilon2"].max() <= 2e-3
    assert table["amplitude"][-1] == pytest.approx(0.01, rel=1e-13)  # measured 0
    assert table.parameters["velocity"] == 0.5
    assert table.settings["analysis"] == "backbone"
    assert table.special("EP") == [(n - 1, "EP")]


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


def test_cli_fold_curve_of_a_response(tmp_path, capsys):
    """``response --fold-in force``: the fold curve is traced, passes the cusp and is saved."""
    from contband.cli import main

    out = tmp_path / "fold.h5"
    rc = main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.2", "--frequency",
               "0.5:2", "--harmonics", "5", "--fold-in", "force", "--fold-values", "0.03:0.4",
               "--quiet", "--out", str(out), "--plot", str(tmp_path / "r.png")])
    text = capsys.readouterr().out
    assert rc == 0 and "CP@" in text
    tables = cb.load(out)
    assert len(tables) == 2 and (tmp_path / "r_fold.png").exists()
    curve = tables[[k for k in tables if k.startswith("fold")][0]]
    assert curve["force"].min() < 0.06 < curve["force"].max()  # the cusp is near 0.0516
    # regression pin of the H = 5 cusp quoted in docs/stability.md (this code's value;
    # the H = 1 cusp is checked against its closed form in test_fold_continuation.py)
    (i, _), = curve.special("CP")
    assert curve["force"][i] == pytest.approx(0.0513635021, rel=1e-8)
    assert curve["frequency"][i] == pytest.approx(1.0901095026, rel=1e-8)
