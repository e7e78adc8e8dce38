"""The physical linear mode at every speed: critical speed, supercritical FE artefacts, air."""

import numpy as np
import pytest

import contband as cb
from contband._core.errors import NoSolutionError
from contband.cli import main
from contband.references import moving_string_frequencies
from contband.systems.fluid.band import BandInAir
from contband.systems.linear import GRID_SCALE_LIMIT, linear_modes, string_mode


def test_critical_speed_is_refused():
    for s in (cb.VacuumString(velocity=1.0), BandInAir(velocity=1.0, mesh_level=0)):
        with pytest.raises(NoSolutionError, match="critical speed"):
            s.linear_mode(1)
    # the FE string at V = 1 has only grid-scale transport modes (exact: F = 0 for all)
    lm = linear_modes(cb.VacuumString(velocity=1.0), 4)
    assert np.all(lm.grid_scale[lm.omega / cb.VacuumString().omega_l0 < 20] > 0.45)


def test_backbone_at_critical_speed_is_a_one_line_refusal(capsys):
    assert main(["backbone", "string", "--set", "velocity=1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("contband: error:") and "critical speed" in err
    assert len(err.splitlines()) == 1


# at V = 2 the 12-element mode 1 is 16 % off n|1 - V^2| and says so (it converges below)
@pytest.mark.filterwarnings("ignore:FE frequency of mode 1 at V = 2 is:"
                            "contband.systems.linear.PoorlyResolvedModeWarning")
@pytest.mark.parametrize("velocity", [0.5, 1.05, 1.4, 2.0])
def test_fundamental_is_the_physical_mode(velocity):
    """Mode 1 at any V != 1: continuous with n|1 - V^2|, smooth, converging in the mesh."""
    errs = []
    for ne in (12, 24, 48):
        s = cb.VacuumString(velocity=velocity, n_elements=ne)
        omega, phi = s.linear_mode(1)
        assert s.grid_scale_fraction(phi) < 1e-2
        errs.append(omega / s.omega_l0 / moving_string_frequencies(1, velocity) - 1)
    assert 0 < errs[2] < errs[1] < errs[0] < 0.2  # FE frequencies converge from above
    assert errs[1] / errs[2] > 3.0  # O(h^2)


def test_lost_supercritical_mode_is_explained():
    """12 elements, V = 1.4: mode 3 collides with a grid-scale FE mode at V = 1.2785."""
    s = cb.VacuumString(velocity=1.4)
    with pytest.raises(NoSolutionError, match=r"up to V = 1\.27.*grid-scale FE mode"):
        s.linear_mode(3)
    omega, phi = cb.VacuumString(velocity=1.4, n_elements=48).linear_mode(3)
    assert omega / s.omega_l0 == pytest.approx(2.88, rel=0.03)  # exact 3 |1 - V^2|
    assert cb.VacuumString(velocity=1.4, n_elements=48).grid_scale_fraction(phi) < \
        GRID_SCALE_LIMIT


def test_modes_table_never_prints_spurious_or_negative_frequencies(capsys):
    assert main(["modes", "band", "--set", "velocity=1.05", "--set", "mesh_level=0"]) == 0
    cap = capsys.readouterr()
    rows = [r.split() for r in cap.out.splitlines()[2:]]
    f = [float(r[2]) for r in rows if r[1] != "none"]
    assert len(f) >= 1 and all(0 < x < 1 for x in f)
    assert "none" in cap.out and "note: mode" in cap.err
    assert main(["modes", "band", "--set", "velocity=1.2", "--set", "mesh_level=0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no periodic free vibration" in err


def test_band_supercritical_fundamental_follows_from_below():
    """Air, coarse fluid: F continuous through V = 1, lost to FE flutter on 12 elements."""
    f = []
    for v in (0.99, 1.01, 1.03):
        om, xi, _ = BandInAir(velocity=v, mesh_level=0).coupled_linear_mode(1)
        f.append(om / BandInAir().omega_l0)
    assert 0 < f[0] < 0.03 and 0 < f[1] < 0.03 and f[1] < f[2] < 0.15
    band = BandInAir(velocity=1.2, mesh_level=0)
    with pytest.raises(NoSolutionError, match="grid-scale FE mode.*uniform stationary added"):
        band.linear_mode(1)


def test_band_supercritical_fundamental_converges_in_the_string_mesh():
    """V = 1.1 (level-0 fluid): the mode exists and converges once the string resolves it.

    Measured F = 1.508, 1.253, 1.211 for 24, 48, 96 elements (12 elements lose it to FE
    flutter at V = 1.06): far above the stationary-added-mass estimate, which has no real
    frequency beyond V = sqrt(1 + 1/mu) = 1.04.
    """
    f = []
    for ne in (24, 48, 96):
        b = BandInAir(velocity=1.1, mesh_level=0, n_elements=ne)
        om, phi = string_mode(b.string, 1, added_mass=b.static_added_mass())
        f.append(om / b.omega_l0)
    d = np.abs(np.diff(f))
    assert d[0] > 4 * d[1] and abs(f[2] / f[1] - 1) < 0.05
    assert 1.0 < f[2] < 1.5


def test_supercritical_band_backbone_refuses_or_starts_at_finite_amplitude(capsys):
    """V = 1.4 in air: the linear start is refused with the reason and the way out; the
    rotating-wave start gives the finite-amplitude branch (HB = estimate at the start)."""
    argv = ["backbone", "band", "--set", "velocity=1.4", "--set", "mesh_level=0", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--start rotating-wave" in err
    band = BandInAir(velocity=1.4, mesh_level=0)
    br = cb.backbone(band, (0.0095, 0.0105), start="rotating_wave", harmonics=4,
                     max_points=6)
    est = cb.rotating_wave(band, 0.01)
    start = min(br.points, key=lambda p: abs(p.s))
    assert start.data["amplitude"] == pytest.approx(0.01, rel=1e-9)
    # an estimate, not a numerical error: it keeps the tension exactly constant and has one
    # harmonic; measured 3.4e-3 relative here (level 0, H = 4), < 1e-4 on level 1 with H = 8
    # (studies/backbone_band_supercritical)
    assert start.data["F"] == pytest.approx(est["F"], rel=1e-2)
    assert start.data["epsilon2"] < 1e-3


def test_the_rotating_wave_branch_is_traced_once_per_run_for_equal_parameters():
    """Several amplitudes of one model in one run (a study, a section's case) share one
    traced branch; separate runs trace their own (nothing outlives a run); the estimate
    is the same bits either way."""
    from contband._core import scope
    from contband.systems.string.rotating_wave import rotating_wave_branch

    s = cb.VacuumString(velocity=1.4)
    alone = [cb.rotating_wave(s, a)["F"] for a in (0.0078, 0.01)]
    assert rotating_wave_branch(s) is not rotating_wave_branch(s)
    with scope.run(fresh=True):
        b = rotating_wave_branch(s)
        assert rotating_wave_branch(cb.VacuumString(velocity=1.4)) is b
        assert rotating_wave_branch(s.with_params(velocity=1.5)) is not b
        assert [cb.rotating_wave(s, a)["F"] for a in (0.0078, 0.01)] == alone
