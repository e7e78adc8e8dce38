"""``contband modes``: linear frequency tables, HDF5 output and error handling."""

import h5py
import numpy as np
import pytest

from contband.cli import main
from contband.references import moving_string_frequencies


def _rows(text):
    return [line.split() for line in text.splitlines()[2:] if line.strip()]


def test_modes_string_matches_exact_frequencies(capsys, tmp_path):
    out = tmp_path / "m.h5"
    assert main(["modes", "string", "--set", "velocity=0.5", "--set", "n_elements=48",
                 "--n-modes", "3", "--out", str(out)]) == 0
    rows = _rows(capsys.readouterr().out.replace("wrote", "").split("\nwrote")[0])
    f = np.array([float(r[2]) for r in rows[:3]])
    # the 48-element FE error (measured 4.6e-4, 1.8e-3, 4.1e-3; O(h^2), tested elsewhere)
    assert np.allclose(f, moving_string_frequencies(np.arange(1, 4), 0.5), rtol=5e-3)
    with h5py.File(out) as h:
        g = h["modes"]
        assert g.attrs["model"] == "string"
        assert np.allclose(g["F"][()], f, rtol=1e-6, atol=0)  # the table prints 6 decimals
        assert g["omega"].shape == (3,)


def test_modes_duffing_single_mode(capsys):
    assert main(["modes", "duffing"]) == 0  # the default 4 modes: the model's only one
    rows = _rows(capsys.readouterr().out)
    assert len(rows) == 1 and float(rows[0][2]) == pytest.approx(1.0)
    assert main(["modes", "duffing", "--n-modes", "3"]) == 2  # more than it has: refused
    assert "--n-modes must be an integer >= 1 and <= 1" in capsys.readouterr().err


def test_modes_band_coupled_and_complex(capsys, tmp_path):
    out = tmp_path / "band.h5"
    assert main(["modes", "band", "--set", "mesh_level=0", "--set", "radiation=all",
                 "--n-modes", "2", "--out", str(out)]) == 0
    rows = _rows(capsys.readouterr().out.split("\nwrote")[0])
    f1, zeta_epmc, im_lam, zeta_true = (float(rows[0][i]) for i in (2, 3, 5, 6))
    assert 0.2 < f1 < 0.35  # air lowers the fundamental to about 0.27
    assert zeta_epmc > 0 and zeta_true > 0
    assert im_lam == pytest.approx(f1, rel=1e-3)  # radiation damping: measured 7.0e-5 apart
    # EPMC xi/(2 omega) damps only the structural mass: larger than the true ratio
    assert zeta_epmc > 5 * zeta_true
    with h5py.File(out) as h:
        lam = h["modes/eigenvalue"][()]
        assert lam.shape == (2,) and np.all(lam.real < 0)


@pytest.mark.parametrize("argv, needle", [
    (["modes", "band", "--set", "mesh_lvl=0"], "unknown parameter(s) mesh_lvl"),
    (["modes", "string", "--n-modes", "0"], "--n-modes: must be an integer >= 1"),
    (["modes", "nosuchmodel"], "valid models"),
    (["modes", "string", "--set", "velocity=-1"], "0 <= velocity <= 5"),
])
def test_modes_bad_input_is_one_line_error(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("contband: error:") and needle in err
    assert len(err.splitlines()) == 1
