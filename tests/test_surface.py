"""Surfaces (Figs. 6-8), free vibration at fixed frequency (Fig. 7) and mode shapes (Fig. 9)."""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband.analyses.backbone import linear_start
from contband.analyses.problems import FreeFrequency
from contband.analyses.shapes import deflection, deflection_of_point, deflection_of_row
from contband.analyses.surface import Surface, _crossings, compare_level, surface
from contband.cli import main
from contband.systems.linear import linear_modes

STRING = cb.VacuumString(n_elements=6)
GRID = [0.55, 0.6, 0.65, 0.7]


def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


@pytest.mark.parametrize("a", [0.02, 1e-7, 0.0])
@pytest.mark.parametrize("h", [1, 4])
def test_free_frequency_jacobian(h, a):
    """Exact at every a, including the expansion used near and at the linear limit a = 0."""
    hb = cb.HarmonicBalance(STRING.with_params(velocity=0.6), h)
    rng = np.random.default_rng(3)
    decay = np.concatenate([[1.0], np.repeat(1.0 / np.arange(1, h + 1) ** 2, 2)])
    psi = (rng.normal(size=(2 * h + 1, hb.n_dof)) * decay[:, None]).ravel()
    prob = FreeFrequency(hb, "velocity", 90.0, STRING.amplitude_dof(), 0.02, 1.0)
    u = np.concatenate([psi, [a, 0.01]])
    j_u, j_lam = prob.jacobian(u, 0.6)
    j_u = _dense(j_u)
    eps = 1e-4 * np.abs(u).max()
    fd = np.column_stack([(prob.residual(u + e, 0.6) - prob.residual(u - e, 0.6)) / (2 * eps)
                          for e in np.eye(u.size) * eps])
    assert np.abs(fd - j_u).max() <= 1e-10 * np.abs(j_u).max()  # measured 1e-13
    dl = (prob.residual(u, 0.601) - prob.residual(u, 0.599)) / 2e-3
    assert np.abs(dl - j_lam).max() <= 1e-8 * np.abs(j_lam).max()  # measured 1e-10


def test_free_frequency_starts_at_the_linear_limit():
    omega = 0.7 * STRING.frequency_scale()
    br = cb.parameter_continuation(STRING, "velocity", (0.5, 0.8), frequency=omega, free=True,
                                   amplitude_max=0.01, harmonics=4)
    assert br.success and br.settings["start"] == "linear"
    assert np.all(br.column("frequency") == omega)  # the frequency is fixed, not solved
    first = br.points[0]
    assert first.data["amplitude"] == 0.0
    assert abs(br.points[-1].data["amplitude"] / 0.01 - 1) <= 1e-10  # located, measured 1e-13
    # independent: the eigenproblem at the found speed has this frequency
    lm = linear_modes(STRING.with_params(velocity=first.lam), 1)
    assert abs(lm.omega[0] / omega - 1) <= 1e-12  # measured 3e-16
    assert np.all(np.diff(br.lam[1:]) > 0)  # hardening: the curve bends to larger V


def test_free_frequency_needs_a_window_and_a_solution():
    with pytest.raises(cb.ParameterError, match="amplitude_max"):
        cb.parameter_continuation(STRING, "velocity", (0.5, 0.8), frequency=1.0, free=True)
    with pytest.raises(cb.NoSolutionError, match="F = 3"):
        cb.parameter_continuation(STRING, "velocity", (0.5, 0.8), free=True,
                                  frequency=3.0 * STRING.frequency_scale(), amplitude_max=0.01,
                                  harmonics=4)


@pytest.fixture(scope="module")
def small_surface():
    return surface(STRING, GRID, (0, 0.01), frequencies=[0.7], amplitudes=[1e-4, 0.005],
                   harmonics=4)


def test_fig7_level_set_agrees_with_direct_continuation(small_surface):
    omega = 0.7 * STRING.frequency_scale()
    direct = cb.parameter_continuation(STRING, "velocity", (0.5, 0.8), frequency=omega,
                                       free=True, amplitude_max=0.01, harmonics=4,
                                       report_at=GRID)
    rows = compare_level(small_surface.frequency_level(0.7), direct, "amplitude")
    assert rows.shape[0] == 2  # V = 0.6 and 0.65 cross F = 0.7 below A/L = 0.01
    # must-show: 1e-3 in A/L; same discretization on both sides: measured 2.6e-14 relative
    assert np.abs(rows[:, 3] / rows[:, 1]).max() <= 1e-11


def test_fig8_level_set_agrees_with_direct_continuation(small_surface):
    direct = cb.parameter_continuation(STRING, "velocity", (0.55, 0.7), amplitude=0.005,
                                       harmonics=4, report_at=GRID[1:-1])
    rows = compare_level(small_surface.amplitude_level(0.005), direct, "F")
    assert rows.shape[0] == 4
    assert np.abs(rows[:, 3] / rows[:, 1]).max() <= 1e-12  # measured 4e-16


def test_level_sets_interpolated_where_not_located(small_surface):
    exact = small_surface.amplitude_level(0.005)
    assert exact.exact.all() and len(exact.velocity) == 4
    near = small_surface.amplitude_level(0.005 * (1 + 1e-6))  # not located: interpolated
    assert not near.exact.any() and len(near.velocity) == 4
    # the cubic interpolation against the located points, with those points removed
    for br, ref in zip(small_surface.branches, exact.result):
        keep = [i for i, p in enumerate(br.points) if p.label != "UZ"]
        cross = _crossings(br.column("amplitude")[keep], br.column("F")[keep],
                           [br.points[i].label for i in keep], 0.005)
        assert len(cross) == 1 and not cross[0][2]
        assert abs(cross[0][1] / ref - 1) <= 1e-4  # measured 1e-7 ... 1.9e-6
    lin = small_surface.amplitude_level(0.0)  # the linear limits
    for v, f in zip(lin.velocity, lin.result):
        assert abs(f - linear_modes(STRING.with_params(velocity=v), 1).omega[0]
                   / STRING.frequency_scale()) <= 1e-12


def test_level_sets_use_the_backbone_inside_the_amplitude_window(small_surface):
    br = small_surface.branch(0.6)
    assert small_surface.window_length(br) == len(br)  # it ends at A1
    # a backbone that passes A1 without its end point being located (as where the
    # frequency passes through zero) counts only up to there
    cut = Surface(small_surface.velocities[1:2], [br], small_surface.settings)
    cut.settings = dict(small_surface.settings, amplitude_range=[0.0, 0.004])
    n = cut.window_length(br)
    assert 0 < n < len(br) and br.points[n].data["amplitude"] > 0.004
    assert br.points[n - 1].data["amplitude"] <= 0.004
    assert cut.amplitude_level(0.005).velocity.size == 0


def test_surface_archive_round_trip_and_mode_shapes(small_surface, tmp_path):
    path = tmp_path / "s.h5"
    cb.write(path, small_surface.archive_branches())
    back = Surface.from_tables(cb.load(path))
    assert np.array_equal(back.velocities, small_surface.velocities)
    a, b = small_surface.frequency_level(0.7), back.frequency_level(0.7)
    assert np.array_equal(a.result, b.result)
    i = small_surface.point_index(0.6, 0.005)
    assert i is not None and back.point_index(0.6, 0.005) == i
    d1 = deflection_of_point(STRING, small_surface.branch(0.6).points[i])
    d2 = deflection_of_row(back.branch(0.6), i)
    assert np.array_equal(d1.w, d2.w) and d1.phase_span == d2.phase_span
    assert abs(d1.amplitude_mid - 0.005) <= 1e-15 and d1.amplitude_span >= d1.amplitude_mid
    assert d1.w.shape == (64, 7) and np.all(d1.w[:, [0, -1]] == 0)


class _Refusing(cb.VacuumString):
    """A string whose linear start refuses above V = 0.5 (as a model without the mode would)."""

    def linear_mode(self, mode):
        if self.p["velocity"] > 0.5:
            raise cb.NoSolutionError(f"no mode {mode} at V = {self.p['velocity']}")
        return super().linear_mode(mode)


def test_surface_records_refusals_and_goes_on():
    surf = surface(_Refusing(n_elements=6), [0.3, 0.6, 0.7], (0, 0.002), harmonics=2)
    assert list(surf.refusals) == [0.6, 0.7] and "no mode 1" in surf.refusals[0.6]
    assert surf.branches[1].status is cb.Status.NO_SOLUTION and len(surf.branches[1]) == 0
    assert surf.branches[0].success and len(surf.branches[0]) > 5
    assert surf.amplitude_level(0.002).velocity.tolist() == [0.3]


def test_linear_phase_span_converges_to_the_travelling_wave():
    """Mode 1 of the moving string is sin(pi x/L) exp(i pi V x/L): span pi V (1 - 2/n_e) over
    the interior nodes; the FE error falls as h^2 (measured 2.7e-3, 6.9e-4 at V = 0.6)."""
    errs = []
    for ne in (24, 48):
        s = cb.VacuumString(n_elements=ne, velocity=0.6)
        u, _ = linear_start(s, 1, 1, s.amplitude_dof())
        d = deflection(s, u[:-2].reshape(3, -1))
        errs.append(abs(d.phase_span - np.pi * 0.6 * (1 - 2 / ne)))
    assert errs[1] <= 1e-3 and 3.5 <= errs[0] / errs[1] <= 4.5
    s0 = cb.VacuumString(n_elements=12)
    u, _ = linear_start(s0, 1, 1, s0.amplitude_dof())
    assert deflection(s0, u[:-2].reshape(3, -1)).phase_span <= 1e-14  # standing wave


def test_cli_surface_and_free_frequency_sweep(tmp_path, capsys):
    out, png = tmp_path / "s.h5", tmp_path / "p.png"
    code = main(["surface", "string", "--set", "n_elements=6", "--velocities", "0.6:0.7:2",
                 "--harmonics", "4", "--frequencies", "0.7", "--quiet", "--out", str(out),
                 "--plot", str(png)])
    text = capsys.readouterr().out
    assert code == 0 and "level F = 0.7" in text and "V =  0.6000  A/L = 0.0047767" in text
    assert Surface.from_tables(cb.load(out)).velocities.tolist() == [0.6, 0.7]
    assert png.exists()  # Fig. 6, the file --plot names; the others beside it
    for suffix in ("fig7", "fig8", "surface", "surface3d"):
        assert (tmp_path / f"p_{suffix}.png").exists()
    code = main(["sweep", "string", "--set", "n_elements=6", "--parameter", "velocity",
                 "--values", "0.5:0.8", "--free-frequency", "0.7", "--harmonics", "4",
                 "--quiet"])
    assert code == 0 and "EP" in capsys.readouterr().out
    assert main(["surface", "duffing", "--velocities", "0:1:2"]) == 2
    assert main(["surface", "string", "--velocities", "1:0:3"]) == 2
