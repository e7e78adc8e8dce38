"""``contband verify`` / ``cb.verify``: HB points checked by time integration.

What is held here: the first-order Jacobians against finite differences; the floor of
the check on exactly periodic orbits (linear systems, where H = 1 is exact); that the
measured distance is the HB error (against a converged HB at the same frequency) and
the measured frequency error of a free orbit the exact one (elliptic integrals); that a
fixed H too low for the tolerance is flagged, an unstable point is integrated over one
period with its Floquet growth, an EPMC point with the artificial term; the band through
its modal state model (sparse); the vacuum string's backbone; the command line.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import contband as cb
from contband.analyses.integration import FirstOrder, Orbit
from contband.analyses.verify import select_points, verify
from contband.cli import main
from contband.references import duffing_backbone_frequency

B1 = dict(c=0.1, k3=1.0, force=0.1)


def _fd_jacobian(fo, y, eps=1e-7):
    cols = [(fo.rhs(0.3, y + eps * e) - fo.rhs(0.3, y - eps * e)) / (2 * eps)
            for e in np.eye(y.size)]
    return np.column_stack(cols)


class _Lumped(cb.System):
    """Three unit masses in a chain with cubic springs to ground (a diagonal mass)."""

    name = "lumped"

    @property
    def n_dof(self):
        return 3

    def mass(self):
        return np.diag([1.0, 2.0, 0.5])

    def damping(self):
        return 0.02 * np.eye(3)

    def stiffness(self):
        return np.array([[2.0, -1, 0], [-1, 2, -1], [0, -1, 2]])

    def nonlinear_force(self, q, qd):
        return q**3 + 0.1 * q * qd

    def nonlinear_tangent(self, q, qd):
        return 3 * q**2 + 0.1 * qd, 0.1 * q

    @property
    def tangent_pattern(self):
        return np.arange(3), np.arange(3)

    def excitation(self):
        return (cb.Excitation(1, np.array([0.1, 0.0, 0.0])),)


@pytest.fixture(scope="module")
def small_band():
    return cb.BandInAir(velocity=0.5, force=0.5, damping=0.5, mesh_level=0,
                        formulation="modal")


def test_first_order_jacobians_match_finite_differences(small_band):
    from contband.analyses.stability import state_model

    rng = np.random.default_rng(1)
    lumped = _Lumped()
    cases = [FirstOrder(lumped, 1.3), FirstOrder(lumped, 1.3, sparse=True),
             FirstOrder(cb.VacuumString(velocity=0.5, n_elements=4), 200.0, xi=0.3)]
    st = state_model(small_band, None)
    plain, lead = FirstOrder(st, 40.0), FirstOrder(st, 40.0, leading=st.n_string)
    cases += [plain, lead]
    for fo in cases:
        y = 1e-2 * rng.standard_normal(fo.size)
        j = fo.jacobian(0.3, y)
        j = j.toarray() if hasattr(j, "toarray") else j
        # measured 1e-11 .. 2e-9 (central differences)
        assert np.abs(j - _fd_jacobian(fo, y)).max() <= 1e-6 * np.abs(j).max()
    # the coordinates y_A = q_A + M_AA^-1 M_AS q_S of the band describe the same motion
    z = 1e-3 * rng.standard_normal(plain.size)
    dz, dy = plain.rhs(0.2, z), lead.rhs(0.2, lead.to_state(z))
    assert np.abs(lead.to_state(dz) - dy).max() <= 1e-12 * np.abs(dy).max()  # 1.8e-14


def test_floor_on_exact_orbits():
    """Linear systems: H = 1 is exact, so what verify reports is its own floor."""
    forced = cb.forced_response(cb.Duffing(c=0.1, k3=0.0, force=0.1), (0.5, 1.5),
                                harmonics=1, max_points=15)
    free = cb.backbone(cb.Duffing(k3=0.0), (0.1, 1.0), harmonics=1, max_points=6)
    for br in (forced, free):
        v = verify(br, points="0,-1", periods=1)
        assert v.ok and v.integrator["rtol"] == 1e-7
        for r in v.rows:  # measured 5e-11 .. 3.3e-8 (Radau, rtol 1e-7)
            assert r.defect < 2e-6 and r.distance < 2e-6 and r.error < 2e-6
            assert not r.frequency_error > 2e-6
    assert [r.kind for r in v.rows] == ["free", "free"]


def _newton(hb, x, omega):
    for _ in range(30):
        ev = hb.evaluate(x, omega, jacobian=True)
        dx = np.linalg.solve(ev.jac_x, ev.residual)
        x = x - dx
        if np.abs(dx).max() < 1e-14 * np.abs(x).max():
            break
    return x


@pytest.fixture(scope="module")
def b1_low():
    return cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics=1)


def test_too_few_harmonics_are_flagged_and_the_error_is_the_hb_error(b1_low):
    v = verify(b1_low, points="AM")
    row = v.rows[0]
    assert not v.ok and not row.ok and row.error > 10 * v.tol  # measured 0.043
    # the HB error itself: the H = 1 solution against a converged one at its frequency
    p = b1_low.points[row.index]
    omega, X1 = p.data["omega"], p.data["_x"]
    hb = cb.HarmonicBalance(cb.Duffing(**B1), 15)
    X = hb.coefficients(_newton(hb, cb.HarmonicBalance.pad(X1.ravel(), 1, 15), omega))
    tau = np.linspace(0, 2 * np.pi, 2001)
    q1, _ = Orbit(X1, omega).at_phase(tau)
    q, _ = Orbit(X, omega).at_phase(tau)
    err = np.abs(q1 - q).max() / Orbit(X1, omega).oscillation([0])
    # shooting finds the true orbit: its distance from the HB orbit is the HB error
    assert row.error == pytest.approx(err, rel=1e-4)  # measured 1.1e-7 relative
    # the trajectory from the HB state is a bound of another kind (here 2.9 err)
    assert row.distance > err


def test_b1_meets_the_contract_with_auto_and_unstable_points_get_one_period():
    br = cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics="auto")
    mid = [i for i, p in enumerate(br.points) if br.special("LP")[0][0] < i
           < br.special("LP")[1][0]]
    v = verify(br, points=f"AM,LP1,{mid[len(mid) // 2]}", periods=2)
    assert v.ok, str(v)
    am, lp, unstable = v.rows
    assert am.periods == 2 and am.multiplier < 1 and am.multiplier_source == "monodromy"
    # the monodromy matrix of the shooting and Hill's method agree (measured 6e-8, 1.3e-7)
    from contband.analyses.stability import floquet
    for r in (am, unstable):
        p = br.points[r.index]
        hill = floquet(cb.HarmonicBalance(cb.Duffing(**B1), int(p.data["harmonics"])),
                       p.data["_x"].ravel(), p.data["omega"])
        assert r.multiplier == pytest.approx(np.abs(hill.multipliers).max(), rel=1e-5)
    # a fold: a multiplier at +1, shooting at its frequency is singular
    assert abs(lp.multiplier - 1.0) < 1e-3 and "a fold" in lp.note
    assert unstable.periods == 1 and unstable.multiplier > 1.05  # measured 1.16
    assert unstable.limit == pytest.approx(v.tol * unstable.multiplier)
    assert "unstable" in unstable.note
    assert max(r.error for r in (am, unstable)) < v.tol  # measured 3.0e-6, 1.0e-6


def test_free_orbit_frequency_error_is_the_exact_one():
    br = cb.backbone(cb.Duffing(), (0.5, 1.5), harmonics=1, max_points=8)
    v = verify(br, points="-1", periods=1)
    row, p = v.rows[0], br.points[-1]
    assert row.kind == "free" and not row.ok
    # the orbit through the HB state (q0, 0) has the amplitude q0: its exact period
    q0 = Orbit(p.data["_x"], p.data["omega"]).state(0.0)[0]
    exact = float(duffing_backbone_frequency(q0))
    expected = abs(p.data["omega"] / exact - 1.0)  # |T* - T| / T
    assert row.frequency_error == pytest.approx(expected, rel=1e-6)  # measured 6e-10 rel
    auto = verify(cb.backbone(cb.Duffing(), (0.5, 1.5), max_points=8), points="-1",
                  periods=1)
    assert auto.ok and auto.rows[0].frequency_error < 1e-4  # measured 1.2e-5


def test_a_free_orbit_of_the_right_shape_at_the_wrong_frequency_fails():
    # the same HB orbit with its frequency 1e-3 off: shooting finds the same true orbit
    # (the error, the shape re-timed to the true period, stays 3.6e-5 < tol), the period is
    # 1e-3 off the true one (plus the point's own 1.2e-5): the point fails on that alone
    br = cb.backbone(cb.Duffing(), (0.5, 1.5), max_points=8)
    before = verify(br, points="-1", periods=1).rows[0]
    br.points[-1].data["omega"] *= 1.001
    v = verify(br, points="-1", periods=1)
    row = v.rows[0]
    assert before.ok and row.kind == "free"
    assert row.error == pytest.approx(before.error, rel=1e-3) and row.error < v.tol
    assert row.frequency_error == pytest.approx(1e-3, abs=3e-5)  # measured 1.012e-3
    assert not row.ok and not v.ok


def _linear_orbit():
    """The exact (H = 1) forced orbit of the linear oscillator m = k = 1, c = 0.1: the
    branch, its last point, omega, a copy of the point's coefficients, and the state
    matrix A of z' = Az."""
    m, c, k = 1.0, 0.1, 1.0
    br = cb.forced_response(cb.Duffing(c=c, k3=0.0, force=0.5), (0.5, 2.0), harmonics=1,
                            max_points=6)
    p = br.points[-1]
    return (br, p, p.data["omega"], np.array(p.data["_x"], dtype=float),
            np.array([[0.0, 1.0], [-k / m, -c / m]]))


def test_defects_of_a_perturbed_linear_orbit_are_those_of_its_transition_matrix():
    # the exact (H = 1) forced orbit of a linear oscillator with its cosine coefficient
    # raised by delta: the HB state is delta off the orbit in position only, so after one
    # period it is (Phi(T) - I)(delta, 0) off, Phi = expm(A T); the true orbit is the
    # unperturbed one, delta cos(omega t) away from the HB orbit (the error)
    br, p, w, X, a = _linear_orbit()
    delta = 1e-3 * Orbit(X, w).oscillation(np.arange(1))
    X[1, 0] += delta
    p.data["_x"] = X
    amp = Orbit(X, w).oscillation(np.arange(1))
    row = verify(br, points="-1", periods=1).rows[0]
    phi = scipy.linalg.expm(a * 2 * np.pi / w)
    dz = (phi - np.eye(2)) @ np.array([delta, 0.0])
    # measured 1.0e-6, 3.5e-6 and 2e-7 relative (the integration's rtol)
    assert row.defect == pytest.approx(abs(dz[0]) / amp, rel=1e-4)
    assert row.defect_velocity == pytest.approx(abs(dz[1]) / (w * amp), rel=2e-4)
    assert row.error == pytest.approx(delta / amp, rel=1e-4)
    assert not row.ok  # 1e-3 > tol


def test_without_shooting_a_point_must_pass_on_defect_and_distance(monkeypatch):
    # a large model's check (no shooting, forced here on the linear oscillator): the HB
    # state moved off the orbit along the direction (Phi(T) - I) maps to zero position, so
    # the position defect vanishes while the trajectory strays 1e-3 from the HB orbit
    # between the ends: the distance alone fails the point
    import contband.analyses.verify as verify_module

    monkeypatch.setattr(verify_module, "SHOOT_MAX", 0)
    br, p, w, X, a = _linear_orbit()
    phi = scipy.linalg.expm(a * 2 * np.pi / w) - np.eye(2)
    dz = np.array([-phi[0, 1], phi[0, 0]])
    dz *= 1e-3 * Orbit(X, w).oscillation(np.arange(1)) / np.abs(dz).max()
    X[1, 0] += dz[0]  # q(0) = a_1
    X[2, 0] += dz[1] / w  # q'(0) = omega b_1
    p.data["_x"] = X
    amp = Orbit(X, w).oscillation(np.arange(1))
    row = verify(br, points="-1", periods=1).rows[0]
    assert "judged on defect and distance" in row.note
    # q(t) - q_HB(t) = [Phi(t) dz]_q - (da_1 cos wt + db_1 sin wt), its largest value
    t, step = np.linspace(0.0, 2 * np.pi / w, 4001, retstep=True)
    e, z = scipy.linalg.expm(a * step), [dz]
    for _ in t[1:]:
        z.append(e @ z[-1])  # Phi(t_i) dz
    dev = np.array(z)[:, 0] - dz[0] * np.cos(w * t) - dz[1] / w * np.sin(w * t)
    assert row.distance == pytest.approx(np.abs(dev).max() / amp, rel=1e-4)
    assert row.defect <= 1e-7 < row.limit < row.distance  # measured 1.4e-9, 1.7e-3
    assert not row.ok


def test_damped_backbone_is_verified_with_its_epmc_term():
    br = cb.backbone(cb.Duffing(c=0.05), (0.01, 1.0), max_points=10)
    v = verify(br, points="-1", periods=1)
    assert v.ok and v.rows[0].kind == "EPMC" and "EPMC" in v.rows[0].note
    assert v.rows[0].error < 1e-5  # measured 2.0e-7


def test_static_offset_is_not_counted_as_amplitude():
    """A quadratic stiffness shifts the orbit: A is the oscillation about the mean."""
    br = cb.forced_response(cb.Duffing(c=0.1, k2=0.6, k3=0.0, force=0.3), (0.5, 0.6),
                            harmonics="auto", max_points=6)
    X = br.points[-1].data["_x"]
    amp = Orbit(X, br.points[-1].data["omega"]).oscillation([0])
    assert abs(X[0, 0]) > 0.05 * amp  # measured 0.099: a real offset
    v = verify(br, points="-1", periods=1)
    assert v.ok and v.rows[0].error < 1e-4  # measured 1.9e-6


def test_band_through_its_modal_state_model(small_band):
    w0 = small_band.omega_l0
    br = cb.forced_response(small_band, (0.22 * w0, 0.225 * w0), harmonics=8, max_points=5)
    v = verify(br, points="-1", periods=1)
    assert v.ok, str(v)
    assert "modal state model" in v.model and v.integrator["jacobian"] == "sparse"
    assert v.rows[0].distance < 1e-5  # far from the peak: measured 1.2e-7


def test_vacuum_string_backbone_from_its_archive(tmp_path):
    br = cb.backbone(cb.VacuumString(velocity=0.5, n_elements=6), (0.0, 0.004), max_points=8)
    cb.write(tmp_path / "bb.h5", br)
    table = cb.load(tmp_path / "bb.h5")["backbone"]  # the model rebuilt from its settings
    v = cb.verify(table, points="0,-1", periods=1)
    assert v.rows[0].skipped  # the exact linear limit: nothing to integrate
    assert v.ok and v.rows[1].kind == "free" and v.rows[1].error < 1e-6  # measured 5e-8


def test_select_points():
    entries = ["", "LP", "", "", "LP", "", "EP"]
    assert select_points("all", entries) == list(range(7))
    assert select_points("special", entries) == [1, 4, 6]
    assert select_points("0,-1,LP2,2:3", entries) == [0, 2, 3, 4, 6]
    assert select_points(None, entries) == list(range(7))
    for bad, why in (("9", "indices"), ("3:1", "ranges"), ("BP", "no point labelled 'BP'"),
                     ("LP3", "labels"), ("x", "indices")):
        with pytest.raises(cb.ParameterError, match=why):
            select_points(bad, entries)


def test_cli(tmp_path, capsys, b1_low):
    br = cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics=7, max_points=12)
    cb.write(tmp_path / "b1.h5", br)
    assert main(["verify", str(tmp_path / "b1.h5"), "--points", "0,-1", "--periods", "1",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "all 2 checked points meet the contract" in out and "Radau, rtol 1e-07" in out
    b1_low.name = "low"
    cb.write(tmp_path / "low.h5", b1_low)
    assert main(["verify", str(tmp_path / "low.h5"), "--points", "AM", "--quiet"]) == 1
    assert "1 of 1 checked points miss the contract" in capsys.readouterr().out
    for args in (["--branch", "nope"], ["--points", "BP"], ["--rtol", "1e-3"]):
        assert main(["verify", str(tmp_path / "b1.h5"), *args]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    # a model this installation cannot rebuild: one line, exit 1
    br.settings["system"] = dict(br.settings["system"], **{"class": "Gone", "model": "gone"})
    br.name = "gone"
    cb.write(tmp_path / "gone.h5", br)
    assert main(["verify", str(tmp_path / "gone.h5")]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out == ["branch 'gone': cannot be verified: its model class Gone (model 'gone') "
                   "is not importable here; import its module or pass system="]
