"""A user model that is wrong is reported as such (issue 18, item 4).

A ``System`` whose force returns NaN/inf or raises mid-branch, whose tangent has the
wrong shape, the wrong values, misses an entry of its pattern or its velocity part, whose
load or parameter derivative has the wrong shape: each ends in a ``ModelError`` (at the
start, where there is nothing to keep) or in a branch kept with ``Status.MODEL_ERROR``
whose message names the method, the quantity and the point. The tangent check against
central differences must never fire on a correct model: every built-in one at random
states of several sizes.
"""

from __future__ import annotations

import numpy as np
import pytest

import contband as cb
from contband import Excitation, LinearDerivative, Parameter, System
from contband._core.status import Status
from contband.cli import main
from contband.discretizations import model_checks

FAULTS = ("none", "nan_mid", "inf_mid", "raise_mid", "tnan_mid", "nan_start", "tshape",
          "tscale", "tmiss_qd", "pattern", "transposed", "fshape", "exc_shape", "exc_type",
          "deriv_nan", "deriv_shape", "dk_shape", "tuple_len", "velocity_ok")


class Faulty(System):
    """Two masses, a cubic spring on mass 1; ``fault`` plants one mistake."""

    name = "faulty"
    parameters = (
        Parameter("k3", 1.0, "N/m^3", "cubic spring on mass 1"),
        Parameter("c", 0.05, "N s/m", "dashpots", lower=0.0),
        Parameter("force", 0.3, "N", "force on mass 1"),
        Parameter("kc", 0.5, "N/m", "coupling"),
        Parameter("fault", "none", doc="the planted mistake", kind="choice", choices=FAULTS),
    )
    continuable = ("k3", "c", "force", "kc")

    @property
    def n_dof(self):
        return 2

    def mass(self):
        return np.eye(2)

    def damping(self):
        return self.p["c"] * np.eye(2)

    def stiffness(self):
        kc = self.p["kc"]
        return np.array([[1.0 + kc, -kc], [-kc, 1.0 + kc]])

    def nonlinear_force(self, q, qd):
        b = self.p["fault"]
        f = np.zeros_like(q)
        f[:, 0] = self.p["k3"] * q[:, 0] ** 3
        f[:, 1] = 0.2 * q[:, 0] * q[:, 1] ** 2 if b == "transposed" else 0.0
        if b == "nan_mid":  # a square root beyond its domain
            f[:, 0] += 0.0 * np.sqrt(0.8 - q[:, 0] ** 2)
        if b == "inf_mid":
            f[:, 0] += np.where(np.abs(q[:, 0]) > 0.9, np.inf, 0.0)
        if b == "raise_mid" and np.max(np.abs(q[:, 0])) > 0.9:
            raise ValueError("amplitude beyond my table")
        if b == "nan_start":
            f[:, 0] += np.nan
        if b in ("tmiss_qd", "velocity_ok"):  # a velocity term (tmiss_qd: no dfdqd)
            f[:, 1] += 0.3 * qd[:, 1] ** 3
        return f[:, :1] if b == "fshape" else f

    @property
    def tangent_pattern(self):
        b = self.p["fault"]
        if b == "pattern":  # (0, 1) instead of (0, 0)
            return np.array([0]), np.array([1])
        if b == "transposed":  # df1/dq0 = 0.2 q1^2 put at (0, 1)
            return np.array([0, 0, 1]), np.array([0, 1, 1])
        if b == "velocity_ok":  # the velocity term's df1/dqd1 at (1, 1)
            return np.array([0, 1]), np.array([0, 1])
        return np.array([0]), np.array([0])

    def nonlinear_tangent(self, q, qd):
        b = self.p["fault"]
        d = 3.0 * self.p["k3"] * q[:, :1] ** 2
        if b == "tshape":
            return d.T, None
        if b == "tscale":
            return 2.0 * d, None
        if b == "tnan_mid":
            return np.where(np.abs(q[:, :1]) > 0.9, np.nan, d), None
        if b == "transposed":
            return np.hstack([d, 0.2 * q[:, 1:] ** 2, 0.4 * q[:, :1] * q[:, 1:]]), None
        if b == "tuple_len":
            return (d,)
        if b == "velocity_ok":
            z = np.zeros_like(d)
            return np.hstack([d, z]), np.hstack([z, 0.9 * qd[:, 1:] ** 2])
        return d, None

    def excitation(self):
        if self.p["fault"] == "exc_shape":
            return (Excitation(1, np.array([self.p["force"], 0.0, 0.0])),)
        if self.p["fault"] == "exc_type":
            return ([self.p["force"], 0.0],)
        return (Excitation(1, np.array([self.p["force"], 0.0])),)

    def linear_derivative(self, name):
        self.require_continuable(name)
        if name == "kc":
            dk = np.array([[1.0, -1.0], [-1.0, 1.0]])
            return LinearDerivative(dK=dk[:1] if self.p["fault"] == "dk_shape" else dk)
        if name == "c":
            return LinearDerivative(dC=np.eye(2))
        if name == "force":
            return LinearDerivative(dexcitation=(Excitation(1, np.array([1.0, 0.0])),))
        return LinearDerivative()

    def nonlinear_force_derivative(self, name, q, qd):
        if name != "k3":
            return None
        d = np.zeros_like(q)
        d[:, 0] = np.nan if self.p["fault"] == "deriv_nan" else q[:, 0] ** 3
        return d[:, :1] if self.p["fault"] == "deriv_shape" else d


@pytest.fixture(autouse=True)
def _fresh_checks():
    """Every test sees the tangent check again (it runs once per model per process)."""
    model_checks._checked.clear()
    model_checks._attempts.clear()
    yield
    model_checks._checked.clear()
    model_checks._attempts.clear()


def _response(fault, **kw):
    return cb.forced_response(Faulty(fault=fault), (0.5, 2.5), max_points=150, **kw)


def test_a_correct_model_runs_to_the_end():
    assert _response("none", stability=True).status is Status.REACHED_END
    assert _response("velocity_ok", stability=True).status is Status.REACHED_END
    assert cb.backbone(Faulty(), (0.0, 1.5), max_points=150).status is Status.REACHED_END


@pytest.mark.parametrize("fault,words", [
    ("nan_mid", "Faulty.nonlinear_force returned NaN at"),
    ("inf_mid", "Faulty.nonlinear_force returned inf at"),
    ("raise_mid", "Faulty.nonlinear_force raised ValueError: amplitude beyond my table"),
    ("tnan_mid", "Faulty.nonlinear_tangent (dfdq) returned NaN at"),
])
@pytest.mark.parametrize("analysis", ["response", "backbone"])
def test_nan_inf_or_an_exception_mid_branch_keeps_the_branch_and_names_the_point(
        fault, words, analysis):
    br = (_response(fault, stability=True) if analysis == "response"
          else cb.backbone(Faulty(fault=fault), (0.0, 1.5), max_points=150))
    assert br.status is Status.MODEL_ERROR
    assert len(br) >= 10  # the points before the model failed are kept
    assert br.message.startswith("stopped: " + words), br.message
    n = len(br)
    assert f"(computing point {n}, after point {n - 1} (F = " in br.message
    assert np.all(np.abs(br.column("amplitude")) < 1.0)  # up to where the model ends


@pytest.mark.parametrize("fault,words", [
    ("nan_start", "Faulty.nonlinear_force returned NaN at 7 of 7 time samples"),
    ("tshape", "Faulty.nonlinear_tangent (dfdq) returned shape (1, 7); expected (7, 1)"),
    ("tuple_len", "Faulty.nonlinear_tangent must return a pair (dfdq, dfdqd or None)"),
    ("fshape", "Faulty.nonlinear_force returned shape (7, 1); expected (7, 2)"),
    ("tscale", "Faulty.nonlinear_tangent (dfdq) does not match central differences of "
               "Faulty.nonlinear_force: at DOF 0"),
    ("pattern", "Faulty.nonlinear_tangent (dfdq) does not match central differences"),
    ("transposed", "Faulty.nonlinear_tangent (dfdq) does not match central differences"),
    ("tmiss_qd", "Faulty.nonlinear_tangent returned None for dfdqd (no velocity "
                 "dependence), but Faulty.nonlinear_force changes with dq/dt: at DOF 1"),
    ("exc_shape", "Faulty.excitation()[0].cos has shape (3,); expected (2,) (n_dof = 2)"),
    ("exc_type", "Faulty.excitation()[0] is list, not an Excitation"),
])
def test_a_wrong_model_is_refused_at_the_start_with_the_method_and_the_quantity(fault,
                                                                                words):
    with pytest.raises(cb.ModelError) as exc:
        _response(fault)
    assert str(exc.value).startswith(words), str(exc.value)
    assert "\n" not in str(exc.value)


def test_the_tangent_check_gives_both_values_and_the_state():
    with pytest.raises(cb.ModelError, match=r"relative error 0\.5, max \|q\| = "):
        _response("tscale")


@pytest.mark.parametrize("fault,name,words", [
    ("deriv_nan", "k3", "Faulty.nonlinear_force_derivative ('k3') returned NaN"),
    ("deriv_shape", "k3", "Faulty.nonlinear_force_derivative ('k3') returned shape (21, 1)"),
    ("dk_shape", "kc", "Faulty.linear_derivative('kc').dK has shape (1, 2); expected (2, 2)"),
])
def test_a_wrong_parameter_derivative_is_named(fault, name, words):
    with pytest.raises(cb.ModelError) as exc:
        cb.parameter_continuation(Faulty(fault=fault), name, (0.1, 3.0), frequency=1.2,
                                  max_points=50)
    assert str(exc.value).startswith(words), str(exc.value)


def test_a_tangent_that_vanishes_where_checked_is_checked_later():
    # at k3 = 0 the force and its tangent are zero: no verdict, the next model is checked
    model = Faulty(fault="tscale", k3=0.0)
    br = cb.parameter_continuation(model, "k3", (0.0, 3.0), frequency=1.2, max_points=50)
    assert br.status is Status.MODEL_ERROR
    assert "does not match central differences" in br.message


def test_an_approximate_tangent_on_purpose_opts_out():
    class Approximate(Faulty):
        check_tangent = False

    br = cb.backbone(Approximate(fault="tscale"), (0.0, 0.3), max_points=100)
    assert br.status is not Status.MODEL_ERROR


def _builtin_models():
    from contband.systems.coupled_duffing import CoupledDuffing
    from contband.systems.duffing import Duffing
    from contband.systems.fluid.band import BandInAir
    from contband.systems.fluid.modal_state import ModalStateBand
    from contband.systems.string.kirchhoff import KirchhoffString
    from contband.systems.string.vacuum import VacuumString
    from contband.systems.subharmonic import Subharmonic

    yield Duffing(c=0.1), 1.0
    yield CoupledDuffing(), 1.0
    yield Subharmonic(Duffing(), 2), 1.0
    yield VacuumString(n_elements=8), 0.01
    yield VacuumString(n_elements=8, strain="moderate"), 0.01
    yield KirchhoffString(), 0.01
    yield BandInAir(mesh_level=0), 0.01
    yield Faulty(fault="velocity_ok"), 1.0  # a velocity-dependent force, exact dfdqd
    yield ModalStateBand(mesh_level=0, formulation="modal", n_modes=6), 0.01


@pytest.mark.parametrize("size", [1e-3, 0.1, 1.0, 3.0])
def test_the_tangent_check_never_fires_on_a_correct_model(size):
    rng = np.random.default_rng(7)
    for model, scale in _builtin_models():
        for _trial in range(3):
            model_checks._checked.clear()
            q = size * scale * rng.standard_normal((9, model.n_dof))
            qd = size * scale * rng.standard_normal((9, model.n_dof))
            dfdq, dfdqd = model.nonlinear_tangent(q, qd)
            model_checks.check_tangent(model, q, qd, dfdq, dfdqd)  # raises if wrong
            assert model_checks._key(model) in model_checks._checked, type(model)


def test_the_command_line_gives_one_line_for_a_wrong_model(capsys):
    # the library's own model with a planted wrong tangent, through the CLI's one line
    from contband.systems.duffing import Duffing

    class Wrong(Duffing):
        def nonlinear_tangent(self, q, qd):
            dfdq, dfdqd = super().nonlinear_tangent(q, qd)
            return 1.5 * dfdq, dfdqd

    from contband.cli import _common

    _common.MODELS["wrong_duffing"] = (Wrong, _common.MODELS["duffing"][1])
    try:
        assert main(["backbone", "wrong_duffing", "--quiet"]) == 2
    finally:
        del _common.MODELS["wrong_duffing"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "contband: error: Wrong.nonlinear_tangent (dfdq) does not match"), err


def test_a_check_that_says_nothing_gives_up_after_a_few_tries(monkeypatch):
    # k3 = 0 all along: every comparison is inconclusive; the force is not evaluated
    # four more times per Jacobian for the whole run
    calls = []
    monkeypatch.setattr(model_checks, "_differences", lambda *a: calls.append(1) or (
        np.zeros_like(a[1]), 0.0))
    br = cb.backbone(Faulty(k3=0.0), (0.0, 1.0), max_points=60)
    assert len(br) > 20 and len(calls) == 2 * model_checks.MAX_ATTEMPTS
