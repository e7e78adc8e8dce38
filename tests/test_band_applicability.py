"""A band-in-air parameter set where it has no effect is refused, before the mesh.

The rule (``contband.systems.fluid.domain.APPLICABILITY``) refuses a value other than the
parameter's default; a default never, so copies, pickles and archives (which carry every
value) rebuild any model that was accepted.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import contband as cb
from contband.cli import main
from contband.systems.fluid import band as band_module
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.modal_state import ModalStateBand

COARSE = dict(mesh_level=0, n_elements=6)

REFUSED = [
    (dict(n_modes=20), "n_modes = 20 applies only with formulation = modal; got formulation "
     "= decomposed"),
    (dict(formulation="full", n_modes=5), "n_modes = 5 applies only with formulation = "
     "modal; got formulation = full"),
    (dict(modal_damping="diagonal", radiation="all"), "modal_damping = diagonal applies only "
     "with formulation = modal; got formulation = decomposed"),
    (dict(formulation="modal", modal_damping="diagonal"), "modal_damping = diagonal applies "
     "only with radiation other than none (the damping it approximates is the radiation "
     "condition's); got radiation = none"),
    (dict(formulation="full", static_correction="no"), "static_correction = no applies only "
     "with formulation = modal; got formulation = full"),
    (dict(formulation="modal", static_correction="no"), "static_correction = no applies only "
     "with a truncated mode set (n_modes >= 1; 0 = all modes); got n_modes = 0"),
    (dict(fluid_solver="direct", formulation="full"), "fluid_solver = direct applies only "
     "with formulation = decomposed; got formulation = full"),
    (dict(fluid_solver="direct", formulation="modal", n_modes=10), "fluid_solver = direct "
     "applies only with formulation = decomposed; got formulation = modal"),
]


@pytest.mark.parametrize("kw, message", REFUSED, ids=[m.split(" applies")[0] + " "
                                                      + m.split("; got ")[1]
                                                      for _, m in REFUSED])
def test_refused_before_the_mesh_with_one_line(kw, message, monkeypatch):
    def no_mesh(*args, **kwargs):
        raise AssertionError("the mesh was built before the refusal")

    monkeypatch.setattr(band_module, "fluid_domain", no_mesh)
    with pytest.raises(cb.ParameterError) as info:
        BandInAir(**COARSE, **kw)
    assert str(info.value) == message


def test_static_correction_on_all_modes_of_the_mesh_is_refused():
    n = BandInAir(**COARSE).n_fluid
    with pytest.raises(cb.ParameterError, match=r"^static_correction = no applies only with "
                       rf"a truncated mode set \(1 <= n_modes < {n - 1}, the fluid DOFs minus "
                       rf"one\); got n_modes = {n - 1}$"):
        BandInAir(formulation="modal", n_modes=n - 1, static_correction="no", **COARSE)
    # the same count with the default correction: all modes, accepted
    assert BandInAir(formulation="modal", n_modes=n - 1, **COARSE).modal_theta.size > 0


def test_defaults_never_trigger_the_rule():
    # every formulation with every other parameter on its default; and the defaults
    # named explicitly (a default is what the model does anyway)
    defaults = {p.name: p.default for p in BandInAir.parameters}
    for form in ("full", "decomposed", "modal"):
        for rad in ("none", "all"):
            assert BandInAir(formulation=form, radiation=rad, **COARSE).formulation == form
            explicit = {**defaults, **COARSE, "formulation": form, "radiation": rad}
            assert BandInAir(**explicit).p == explicit


VALID = [
    dict(formulation="modal", n_modes=12, modal_damping="diagonal", static_correction="no",
         radiation="all"),
    dict(formulation="modal", n_modes=0, radiation="z"),
    dict(formulation="decomposed", fluid_solver="direct", radiation="all"),
    dict(formulation="full", radiation="xz", half_model="yes", slit_edges="single"),
]


@pytest.mark.parametrize("kw", VALID, ids=lambda kw: kw["formulation"])
def test_copies_of_a_valid_model_stay_valid(kw):
    band = BandInAir(**COARSE, **kw)
    for copy in (band.with_params(velocity=0.4), band.with_params(air_density=0.6),
                 pickle.loads(pickle.dumps(band)), type(band)(**dict(band.p))):
        assert {k: v for k, v in copy.p.items() if k not in ("velocity", "air_density")} \
            == {k: v for k, v in band.p.items() if k not in ("velocity", "air_density")}
    if band.formulation == "full":  # its condensed twin (coupled_linear_mode, verify)
        assert band.with_params(formulation="decomposed").formulation == "decomposed"


def test_switching_formulation_keeps_a_set_parameter_and_is_refused():
    band = BandInAir(formulation="modal", n_modes=12, **COARSE)
    with pytest.raises(cb.ParameterError, match="^n_modes = 12 applies only with "
                       "formulation = modal; got formulation = decomposed$"):
        band.with_params(formulation="decomposed")
    assert band.with_params(formulation="decomposed", n_modes=0).formulation == "decomposed"


def test_state_model_of_any_valid_band_is_valid():
    # a decomposed band's direct solver does not carry over to the modal state model
    direct = BandInAir(fluid_solver="direct", radiation="all", **COARSE)
    st = ModalStateBand.from_band(direct, n_modes=8)
    assert st.p["fluid_solver"] == "reduced" and st.n_modes == 8
    # all modes of a band truncated without correction: nothing to correct
    trunc = BandInAir(formulation="modal", n_modes=6, static_correction="no", **COARSE)
    assert ModalStateBand.from_band(trunc, n_modes=0).p["static_correction"] == "yes"
    assert ModalStateBand.from_band(trunc).p["static_correction"] == "no"


def test_without_radiation_there_is_no_damping_to_project():
    # why modal_damping needs radiation: D is the radiation condition's, zero without it
    for rad, nonzero in (("none", False), ("z", True)):
        d = BandInAir(radiation=rad, **COARSE).fluid.D
        assert (abs(d).max() > 0 if d.nnz else False) == nonzero
    diag = BandInAir(formulation="modal", n_modes=10, radiation="all", **COARSE)
    full = diag.with_params(modal_damping="full")
    diag = diag.with_params(modal_damping="diagonal")
    s = 3.0 * diag.omega_l0
    assert np.abs(diag._condensed(s)[0] - full._condensed(s)[0]).max() > 0


@pytest.mark.parametrize("argv, line", [
    (["modes", "band", "--set", "mesh_level=0", "--set", "formulation=full", "--set",
      "fluid_solver=direct"], "contband: error: fluid_solver = direct applies only with "
     "formulation = decomposed; got formulation = full"),
    (["backbone", "band", "--set", "n_modes=8"], "contband: error: n_modes = 8 applies only "
     "with formulation = modal; got formulation = decomposed"),
])
def test_cli_refuses_with_one_line(argv, line, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == line and "Traceback" not in captured.out
    assert not list(tmp_path.iterdir())
