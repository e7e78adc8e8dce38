"""Tests of the axially moving string in vacuum (contband.systems.string)."""

from __future__ import annotations

import timeit
import warnings

import numpy as np
import pytest

from contband._core.errors import ParameterError
from contband.references import moving_string_frequencies
from contband.systems.linear import ComplexFrequencyWarning
from contband.systems.string import VacuumString, linear_modes

STRAINS = ("green_lagrange", "moderate")
MESHES = (12, 24, 48, 96)


def _ratios(V, ne, n_modes=3):
    s = VacuumString(velocity=V, n_elements=ne)
    with warnings.catch_warnings():
        # above V = 1 the FE mesh has spurious flutter pairs (reported; not the modes here)
        warnings.filterwarnings("ignore", r".* complex \(flutter\) non-imaginary eigenvalues",
                                ComplexFrequencyWarning)
        r = linear_modes(s, n_modes)
    exact = moving_string_frequencies(np.arange(1, n_modes + 1), V)
    return r.omega / s.omega_l0 / exact


# -- 1. linear limit -----------------------------------------------------------------------


@pytest.mark.parametrize("V", [0.0, 0.5, 0.9, 1.2, 1.5])
def test_linear_frequencies_converge_at_second_order(V):
    ratios = np.array([_ratios(V, ne) for ne in MESHES])  # (n_mesh, 3)
    err = ratios - 1.0
    # FE frequencies converge from above, monotonically, for every mode
    assert np.all(err > 0)
    assert np.all(np.diff(err, axis=0) < 0)
    rate = -np.polyfit(np.log(MESHES), np.log(err[:, 0]), 1)[0]
    assert 1.8 < rate < 2.2, rate
    # Richardson extrapolation (order 2) of the two finest meshes removes > 90 % of the
    # remaining error of every mode (the O(h^4) rest) and hits n|1 - V^2| for mode 1
    extrap = (4.0 * ratios[-1] - ratios[-2]) / 3.0
    assert np.all(np.abs(extrap - 1.0) < 0.1 * err[-1])
    assert abs(extrap[0] - 1.0) < 1e-5


def test_linear_frequencies_12_elements_match_table():
    # physics notes §7: omega_n / exact with 12 linear elements
    np.testing.assert_array_equal(np.round(_ratios(0.0, 12), 4), [1.0029, 1.0115, 1.0259])
    np.testing.assert_array_equal(np.round(_ratios(0.9, 12), 3), [1.019, 1.081, 1.203])
    np.testing.assert_array_equal(np.round(_ratios(0.99, 12), 3), [1.023, 1.100, 1.265])


def test_supercritical_spurious_flutter_is_flagged():
    s = VacuumString(velocity=1.2)
    with pytest.warns(ComplexFrequencyWarning):
        r = linear_modes(s, 3)
    assert r.unstable.size > 0
    assert np.all(np.abs(r.eigenvalues.real) < 2e-13 * r.omega)  # measured 2.1e-15
    # grid-scale flutter pairs -sigma + i omega, sigma + i omega with |sigma| > 0.1 omega_l0
    assert np.all(np.abs(r.unstable.real) > 0.1 * s.omega_l0) and r.unstable.real.max() > 0
    # subcritical undamped: no warning, purely imaginary spectrum
    with warnings.catch_warnings():
        warnings.simplefilter("error", ComplexFrequencyWarning)
        r = linear_modes(VacuumString(velocity=0.9), 5)
    assert r.unstable.size == 0
    assert np.all(np.diff(r.omega) > 0)


def test_linear_modes_solve_quadratic_eigenproblem():
    s = VacuumString(velocity=0.7, damping=0.02)
    r = linear_modes(s, 4)
    M, C, K = s.mass(), s.damping(), s.stiffness()
    for lam, phi in zip(r.eigenvalues, r.shapes.T):
        res = (lam**2 * M + lam * C + K) @ phi
        # measured 6.0e-18
        assert np.linalg.norm(res) < 1e-15 * np.linalg.norm(K) * np.linalg.norm(phi)
        assert lam.real < 0  # damped
    # the modes are transverse (longitudinal ones are c_L/c ~ 37 times higher)
    assert np.abs(r.shapes[s.u_dofs]).max() < 1e-12  # uncoupled at q = 0: measured 0


# -- 2. nonlinear force and tangent ----------------------------------------------------------


def _energy(s: VacuumString, q: np.ndarray) -> float:
    """Strain energy int (T0 eps + EA eps^2 / 2) dx, written independently of the model."""
    L, ne = s.p["length"], s.p["n_elements"]
    h = L / ne
    u = np.concatenate([[0.0], q[0::2], [0.0]])
    w = np.concatenate([[0.0], q[1::2], [0.0]])
    ux, wx = np.diff(u) / h, np.diff(w) / h
    if s.p["strain"] == "green_lagrange":
        eps = ux + 0.5 * (ux**2 + wx**2)
    else:
        eps = ux + 0.5 * wx**2
    ea = s.p["youngs_modulus"] * s.p["width"] * s.p["thickness"]
    return float(np.sum(h * (s.p["tension"] * eps + 0.5 * ea * eps**2)))


def _random_states(s, n_time=5, scale=0.02, seed=0):
    rng = np.random.default_rng(seed)
    q = scale * rng.standard_normal((n_time, s.n_dof))
    q[:, s.u_dofs] *= 0.1  # longitudinal displacements are smaller, as in practice
    return q


@pytest.mark.parametrize("strain", STRAINS)
def test_force_is_energy_gradient(strain):
    s = VacuumString(strain=strain, n_elements=8, velocity=0.6)
    q = _random_states(s, 3)
    fnl = s.nonlinear_force(q, np.zeros_like(q))
    # the elastic linear stiffness is K at V = 0; the transport term only adds
    # K_v = -m v^2 Lambda per field (checked independently here)
    K_el = VacuumString(strain=strain, n_elements=8).stiffness()
    h, v = s.element_length, s.transport_speed
    lap = (2 * np.eye(7) - np.eye(7, k=1) - np.eye(7, k=-1)) / h
    Kv = np.kron(lap, np.eye(2)) * (-s.p["mass_per_length"] * v**2)
    np.testing.assert_allclose(s.stiffness() - Kv, K_el, rtol=1e-12, atol=1e-9)
    for t in range(q.shape[0]):
        step = 1e-7
        grad = np.empty(s.n_dof)
        for i in range(s.n_dof):
            e = np.zeros(s.n_dof)
            e[i] = step
            grad[i] = (_energy(s, q[t] + e) - _energy(s, q[t] - e)) / (2 * step)
        f_int = K_el @ q[t] + fnl[t]
        # central difference of the energy, step 1e-7: measured 4.8e-12 of the largest entry
        assert np.abs(f_int - grad).max() <= 5e-10 * np.abs(grad).max()


@pytest.mark.parametrize("strain", STRAINS)
def test_tangent_matches_finite_differences(strain):
    s = VacuumString(strain=strain)
    q = _random_states(s, 6, seed=1)
    rows, cols = s.tangent_pattern
    vals, dqd = s.nonlinear_tangent(q, np.zeros_like(q))
    assert dqd is None
    assert vals.shape == (6, len(rows))
    # pattern: unique entries, block tridiagonal, exactly 4 (3 n_nodes - 2) nonzeros
    n_nodes = s.n_dof // 2
    assert len(set(zip(rows.tolist(), cols.tolist()))) == len(rows) == 4 * (3 * n_nodes - 2)
    assert np.all(np.abs(rows // 2 - cols // 2) <= 1)
    step = 1e-7
    for t in range(q.shape[0]):
        J = np.zeros((s.n_dof, s.n_dof))
        J[rows, cols] = vals[t]
        Jfd = np.empty_like(J)
        for i in range(s.n_dof):
            e = np.zeros(s.n_dof)
            e[i] = step
            fp = s.nonlinear_force((q[t] + e)[None], None)[0]
            fm = s.nonlinear_force((q[t] - e)[None], None)[0]
            Jfd[:, i] = (fp - fm) / (2 * step)
        # measured 5.8e-11 of the largest entry; symmetric to rounding (measured 0)
        assert np.abs(J - Jfd).max() <= 6e-9 * np.abs(J).max()
        np.testing.assert_allclose(J, J.T, atol=1e-14 * np.abs(J).max())


def test_nonlinear_terms_vanish_at_rest_and_are_second_order():
    s = VacuumString()
    z = np.zeros((2, s.n_dof))
    assert np.all(s.nonlinear_force(z, z) == 0)
    assert np.all(s.nonlinear_tangent(z, z)[0] == 0)
    q = _random_states(s, 1)
    f1 = s.nonlinear_force(1e-3 * q, None)
    f2 = s.nonlinear_force(2e-3 * q, None)
    # leading term quadratic (u-w coupling): doubling the amplitude ~ quadruples the force
    assert 3.9 < np.linalg.norm(f2) / np.linalg.norm(f1) < 4.1


def test_nonlinear_evaluation_is_vectorised_over_time_samples():
    """256 samples cost far less than 256 single ones: no Python loop per sample.

    A ratio of two timings taken alternately in one run (absolute times move with the
    machine's load; benchmarks are in studies/benchmarks). Measured 14; a loop over the
    samples would give about 256.
    """
    s = VacuumString()

    def run(n):
        q = _random_states(s, n)
        qd = np.zeros_like(q)
        return lambda: (s.nonlinear_force(q, qd), s.nonlinear_tangent(q, qd))

    one, many = run(1), run(256)
    t1, t256 = [], []
    for _ in range(5):
        t1.append(timeit.timeit(one, number=50))
        t256.append(timeit.timeit(many, number=50))
    assert min(t256) / min(t1) < 60


# -- 3. parameter derivatives ------------------------------------------------------------------


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("name", VacuumString.continuable)
def test_linear_derivative_matches_finite_differences(name, strain):
    base = VacuumString(strain=strain, velocity=0.7, damping=0.05, force=2.0, n_elements=6)
    p0 = base.p[name]
    d = 1e-4 * p0
    sp, sm = base.with_params(**{name: p0 + d}), base.with_params(**{name: p0 - d})
    ld = base.linear_derivative(name)
    for attr, get in (("dM", "mass"), ("dC", "damping"), ("dK", "stiffness")):
        fd = (getattr(sp, get)() - getattr(sm, get)()) / (2 * d)
        exact = getattr(ld, attr)
        if exact is None:
            assert np.all(fd == 0), (name, attr)
        else:
            scale = max(np.abs(exact).max(), 1e-300)
            # measured <= 1.5e-9 of the largest entry (rounding of the 1e-4 step)
            np.testing.assert_allclose(exact, fd, rtol=0, atol=1e-7 * scale)
            assert np.abs(exact).max() > 0
    ep, em = sp.excitation(), sm.excitation()
    fd_exc = (ep[0].cos - em[0].cos) / (2 * d)
    if ld.dexcitation:
        (ex,) = ld.dexcitation
        assert ex.harmonic == 1
        np.testing.assert_allclose(ex.cos, fd_exc, atol=1e-11)  # measured 1.1e-13
        np.testing.assert_array_equal(ex.sin, 0)
    else:
        assert np.all(fd_exc == 0)
    q = _random_states(base, 3, seed=2)
    fd_nl = (sp.nonlinear_force(q, None) - sm.nonlinear_force(q, None)) / (2 * d)
    dnl = base.nonlinear_force_derivative(name, q, None)
    if dnl is None:
        assert np.all(fd_nl == 0)
    else:
        # linear in the parameter: measured 4.3e-13 of the largest entry
        assert np.abs(dnl - fd_nl).max() <= 5e-11 * np.abs(dnl).max()


def test_force_derivative_from_zero_force():
    s = VacuumString()
    assert s.excitation() == ()
    (ex,) = s.linear_derivative("force").dexcitation
    assert ex.cos[s.force_dof] == 1 and ex.cos.sum() == 1
    (exc,) = s.with_params(force=3.0).excitation()
    np.testing.assert_array_equal(exc.cos, 3.0 * ex.cos)


def test_non_continuable_parameter_raises():
    s = VacuumString()
    with pytest.raises(ParameterError, match="length"):
        s.linear_derivative("length")
    with pytest.raises(ParameterError, match="nonsense"):
        s.linear_derivative("nonsense")


def test_tension_change_keeps_V_fixed():
    s = VacuumString(velocity=0.5)
    t = s.with_params(tension=4 * 170.0)
    assert t.wave_speed == pytest.approx(2 * s.wave_speed)
    assert t.transport_speed == pytest.approx(2 * s.transport_speed)
    # hence F = omega / omega_l0 does not change with T0 (linear problem)
    fs = linear_modes(s, 3).omega / s.omega_l0
    ft = linear_modes(t, 3).omega / t.omega_l0
    np.testing.assert_allclose(fs, ft, rtol=2e-11)  # measured 1.4e-13


# -- 4. structure of the matrices ----------------------------------------------------------


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("V", [0.0, 0.6, 1.3])
def test_matrix_symmetries(V, strain):
    s = VacuumString(velocity=V, damping=0.1, strain=strain)
    M, C, K = s.mass(), s.damping(), s.stiffness()
    assert M.shape == C.shape == K.shape == (22, 22)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    G = C - s.p["damping"] / s.p["mass_per_length"] * M
    np.testing.assert_allclose(G, -G.T, atol=1e-15)
    np.testing.assert_array_equal(K, K.T)
    # consistent mass restricted to interior nodes: m h (n_e - 4/3) per field
    h = s.element_length
    np.testing.assert_allclose(M.sum(), 2 * s.p["mass_per_length"] * h * (12 - 4 / 3))
    # transverse stiffness T0 (1 - V^2) / h on the diagonal
    w = s.w_dofs[3]
    assert K[w, w] == pytest.approx(2 * s.p["tension"] * (1 - V**2) / h)
    assert np.abs(G).max() == pytest.approx(s.p["mass_per_length"] * s.transport_speed)


def test_geometry_helpers():
    s = VacuumString()
    assert s.n_dof == 22
    np.testing.assert_allclose(s.node_x, 0.2 * np.arange(1, 12))
    assert s.mid_span_dof == s.amplitude_dof() == s.force_dof == 2 * 5 + 1
    assert s.node_x[s.mid_span_dof // 2] == pytest.approx(1.2)
    assert s.wave_speed == pytest.approx(100.0)
    assert s.omega_l0 == pytest.approx(130.9, abs=0.05)
    assert s.axial_stiffness == pytest.approx(2.303e5, rel=1e-3)
    q = np.arange(2 * 22, dtype=float).reshape(2, 22)
    w, u = s.transverse(q), s.longitudinal(q)
    assert w.shape == u.shape == (2, 13)
    assert np.all(w[:, [0, -1]] == 0) and np.all(u[:, [0, -1]] == 0)
    np.testing.assert_array_equal(w[:, 1:-1], q[:, 1::2])
    np.testing.assert_array_equal(u[:, 1:-1], q[:, 0::2])
    t = s.with_params(force_position=0.26, force=1.0)
    assert t.node_x[t.force_dof // 2] == pytest.approx(0.6)  # nearest node to 0.624 m
    odd = VacuumString(n_elements=13)
    assert odd.node_x[odd.mid_span_dof // 2] == pytest.approx(2.4 * 7 / 13)
    md = s.metadata()
    for key in ("axial_stiffness", "wave_speed", "omega_l0", "n_dof", "boundary_conditions",
                "strain_measure"):
        assert key in md
    assert md["model"] == "string" and md["n_dof"] == 22


# -- 5. bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"colour": 1}, "colour"),
        ({"tension": -1.0}, "tension"),
        ({"tension": 0.0}, "tension"),
        ({"n_elements": 1}, "n_elements"),
        ({"n_elements": 2.5}, "n_elements"),
        ({"velocity": -0.1}, "velocity"),
        ({"velocity": 6.0}, "velocity"),
        ({"mass_per_length": 0.0}, "mass_per_length"),
        ({"youngs_modulus": "abc"}, "youngs_modulus"),
        ({"damping": -1.0}, "damping"),
        ({"strain": "linear"}, "strain"),
        ({"force_position": 1.0}, "force_position"),
        ({"force_position": 0.01}, "force_position"),
    ],
)
def test_bad_parameters_raise(kwargs, needle):
    with pytest.raises(ParameterError, match=needle):
        VacuumString(**kwargs)


def test_with_params_validates():
    with pytest.raises(ParameterError, match="tension"):
        VacuumString().with_params(tension=-5)


# -- 6. static Kirchhoff--Carrier limit ------------------------------------------------------


def _condensed_cubic(s: VacuumString) -> float:
    """k3 per unit modal mass of w = a sin(pi x/L), u statically condensed (V = 0)."""
    phi = np.zeros(s.n_dof)
    phi[s.w_dofs] = np.sin(np.pi * s.node_x / s.p["length"])
    K = s.stiffness()
    iu, rows, cols = s.u_dofs, *s.tangent_pattern

    def modal_force(a):
        q = a * phi
        for _ in range(30):  # Newton on the longitudinal equilibrium f_u = 0
            f = K @ q + s.nonlinear_force(q[None], None)[0]
            J = K.copy()
            J[rows, cols] += s.nonlinear_tangent(q[None], None)[0][0]
            du = np.linalg.solve(J[np.ix_(iu, iu)], -f[iu])
            q[iu] += du
            if np.abs(du).max() < 1e-15 * a * a:
                break
        f = K @ q + s.nonlinear_force(q[None], None)[0]
        assert np.abs(f[iu]).max() < 1e-8 * np.abs(f).max()
        return phi @ f

    k1 = phi @ K @ phi
    a = 1e-4 * s.p["length"]
    c1 = (modal_force(a) - k1 * a) / a**3  # = k3' + k5' a^2 + ...
    c2 = (modal_force(2 * a) - k1 * 2 * a) / (2 * a) ** 3
    k3 = (4 * c1 - c2) / 3  # eliminate the a^2 term
    return k3 / (phi @ s.mass() @ phi)


@pytest.mark.parametrize("strain", STRAINS)
def test_kirchhoff_carrier_cubic_coefficient(strain):
    s0 = VacuumString(strain=strain)
    ea, t0, m, L = s0.axial_stiffness, s0.p["tension"], s0.p["mass_per_length"], 2.4
    k3_kc = ea * np.pi**4 / (4 * m * L**4)
    if strain == "green_lagrange":
        # the T0 u_x^2 / 2 term of the Green-Lagrange energy stiffens the longitudinal
        # condensation: exact continuum value k3_kc (1 + T0 / (2 (T0 + EA)))
        k3_kc *= 1 + t0 / (2 * (t0 + ea))
    meshes = (12, 24, 48)
    err = np.array([_condensed_cubic(s0.with_params(n_elements=n)) / k3_kc - 1 for n in meshes])
    assert np.all(np.abs(err) < 1e-5) and abs(err[-1]) < 1e-7
    # observed fourth order: with nodal sine interpolation the O(h^2) errors of the
    # quartic energy (sinc^4(pi h / 2L)) and of the consistent modal mass
    # ((2 + cos(pi h / L)) / 3) cancel
    rate = -np.polyfit(np.log(meshes), np.log(np.abs(err)), 1)[0]
    assert 3.8 < rate < 4.2, (err, rate)
