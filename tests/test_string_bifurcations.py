"""Branch points of the vacuum-string backbone at V = 0.5 (issue 4, item 5).

Verification: the FE detuning against its closed form, the structure of the branch
(order of the special points, their modal content, symmetry, switching gives mirror
halves) and the O(h^2) detuning that moves the fold. The locations themselves have no
independent reference: they are **regression pins** of values this code produced
(studies/backbone_string_bifurcations, 24 elements, H = 8; docs/stability.md), kept in
the ``test_regression_pin_*`` functions (marker ``regression``). The modal labels
(``k2w2`` = harmonic 2 in transverse mode 2 of the moving string) come from the energy
decomposition of the study's ``ModalBasis``.
"""

import csv
import importlib.util
import math
import pathlib

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.switching import switch_branch

ROOT = pathlib.Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies/backbone_string_bifurcations"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"bif_{name}", STUDY / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RUN = _load("run")


def _steps_of_the_study():
    """The continuation as the study's table was computed: without the resonance step check.

    Since issue 16 a step over which a growing harmonic component changes sign is retried
    smaller (``contband.analyses.resonance.resonance_jump``). On this branch that resolves
    a 7th-harmonic tongue after the fold (a second fold at A/L = 0.012919, where the branch
    turns back up; ``ds_max = 0.02`` without the check turns there too): the study's
    default steps jumped over it onto the k3w3 part of its table. These tests reproduce
    the study's table (and its branch points on that part) with its own stepping;
    :func:`test_the_step_check_resolves_the_tongue_after_the_fold` checks the default.
    """
    import contband.analyses.tracer as tracer

    mp = pytest.MonkeyPatch()
    mp.setattr(tracer, "resonance_jump", lambda *args: None)
    return mp


@pytest.fixture(scope="module")
def backbone24():
    """24 elements, H = 8, V = 0.5, up to A/L = 0.02: the first BPs and the fold."""
    mp = _steps_of_the_study()
    try:
        with threadpool_limits(limits=1):
            yield RUN.run_backbone(0.5, 24, 8, 0.02, 60)
    finally:
        mp.undo()


def test_the_step_check_resolves_the_tongue_after_the_fold():
    with threadpool_limits(limits=1):
        branch, rec = RUN.run_backbone(0.5, 24, 8, 0.02, 60)
    labels = [s["label"] for s in rec["special"]]
    assert labels[:4] == ["BP", "LP", "BP", "LP"] and branch.success
    lp2 = rec["special"][3]
    # the second fold: where the branch turns back up (measured 0.0129190)
    assert lp2["A"] == pytest.approx(0.012919, rel=1e-4) and lp2["A"] < rec["special"][2]["A"]
    assert branch.column("amplitude")[-1] == pytest.approx(0.02, rel=1e-12)


def _distance(q, polyline):
    a, b = polyline[:-1], polyline[1:]
    t = np.clip(np.einsum("ij,ij->i", q - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return np.min(np.linalg.norm(q - (a + t[:, None] * (b - a)), axis=1))


def _top2(content):
    return {tuple(c[:2]) for c in content[:2]}


def test_fe_detuning_is_exact_at_rest_and_second_order_when_moving():
    # V = 0: discrete sines are exact eigenvectors of the P1 consistent-mass string,
    # omega_n h / c = sqrt(6 (1 - cos t) / (2 + cos t)), t = n pi h / L
    ne = 24
    t = np.arange(1, 5) * math.pi / ne
    exact = np.sqrt((1 - np.cos(t)) / (2 + np.cos(t)))
    det0 = RUN.fe_detuning(cb.VacuumString(velocity=0.0, n_elements=ne))
    for n in (2, 3, 4):
        assert det0[n] == pytest.approx(exact[n - 1] / (n * exact[0]) - 1, rel=1e-8)
        # leading term (n^2 - 1) (pi h / L)^2 / 24
        assert det0[n] == pytest.approx((n * n - 1) * (math.pi / ne) ** 2 / 24, rel=0.02)
    # moving string: the FE detuning is positive and O(h^2), with a larger constant
    for v in (0.5, 0.8):
        d24, d48 = (RUN.fe_detuning(cb.VacuumString(velocity=v, n_elements=m)) for m in (24, 48))
        for n in (2, 3):
            assert d24[n] > det0[n] > 0
            assert math.log2(d24[n] / d48[n]) == pytest.approx(2.0, abs=0.05)


def test_branch_points_found_described_and_passed(backbone24):
    branch, rec = backbone24
    sp = rec["special"]
    labels = [s["label"] for s in sp]
    assert labels[:3] == ["BP", "LP", "BP"]
    bp1, lp, bp2 = sp[:3]
    # the pair of symmetry-breaking BPs straddles the fold (1:3 resonance with mode 3)
    assert bp1["A"] < lp["A"] and bp2["A"] < lp["A"]
    assert _top2(lp["state"]) == {(1, "w1"), (3, "w3")}
    assert _top2(bp1["crossing"]) == {(4, "w4"), (2, "w2")}
    # on the part of the branch that has turned into mode 3 (harmonic 3): a BP whose
    # crossing branch is mostly harmonic 2 of mode 2
    kp = RUN.key_points(rec)
    bp3 = kp["BP3"]
    assert bp3["A"] < bp2["A"] and bp3["F"] < lp["F"]
    assert tuple(bp3["state"][0][:2]) == (3, "w3") and bp3["state"][0][2] > 0.8
    assert tuple(bp3["crossing"][0][:2]) == (2, "w2") and bp3["crossing"][0][2] > 0.4
    # the continuation passes every BP: points follow, beyond the BP amplitude
    i3 = bp3["index"]
    after = branch.column("amplitude")[i3 + 1:]
    assert after.size >= 5 and after.max() > bp3["A"]
    assert np.all(np.diff(branch.column("s")[1:]) > 0)  # [0] is the exact linear limit
    # the mode-1 backbone keeps the symmetry w(tau + pi) = -w(tau) throughout
    assert np.nanmax(branch.column("asymmetry")) < 1e-8


@pytest.mark.regression
def test_regression_pin_special_points_24_elements(backbone24):
    """Regression pins: the locations this code computed (no independent reference).

    A failure means the result changed, not that it became wrong (or right): rerun the
    study and compare. Tolerances follow each point's own location precision, which
    the branch records: the fold is located to 2e-12 of its step, the first and third
    branch points only to 3.8e-6 and 4.9e-4 (``location_converged = 0``: the corrector's
    matrix is singular at a BP and convergence stops next to it), the second to
    locate_tol (the chord corrector keeps the factors of the point before it; full Newton
    located it only to 3.1e-5).
    """
    branch, rec = backbone24
    bp1, lp, bp2 = rec["special"][:3]
    bp3 = RUN.key_points(rec)["BP3"]
    assert lp["A"] == pytest.approx(0.0136136269, rel=1e-6)
    assert lp["F"] == pytest.approx(0.9794506512, rel=1e-6)
    assert bp1["A"] == pytest.approx(0.0136086099, rel=1e-5)
    assert bp2["A"] == pytest.approx(0.0132629364, rel=1e-4)
    assert bp3["A"] == pytest.approx(0.0046536057, rel=5e-3)
    assert bp3["F"] == pytest.approx(0.9208770194, rel=2e-3)
    flags = [p.data["location_converged"] for _, p in branch.special() if p.label in ("BP", "LP")]
    assert flags[:4] == [0.0, 1.0, 1.0, 0.0]


def test_switching_gives_the_second_harmonic_of_mode_two(backbone24):
    branch, rec = backbone24
    basis, system = branch.context["basis"], branch.context["system"]
    index = RUN.key_points(rec)["BP3"]["index"]
    with threadpool_limits(limits=1):
        plus = switch_branch(branch, index, direction=1.0, max_points=25)
        minus = switch_branch(branch, index, direction=-1.0, max_points=25)
    assert len(plus) >= 20
    # symmetry-breaking pitchfork: the two directions are mirror images (w -> -w), the
    # same curve in (A/L, F); the step sequences differ, so compare each point of one with
    # the polyline of the other (normalised by the BP; chord error ~ 6e-5)
    bp = RUN.key_points(rec)["BP3"]
    other = np.c_[plus.column("amplitude") / bp["A"], plus.column("F") / bp["F"]]
    travelled = np.ptp(other, axis=0).max()
    mirror = np.c_[minus.column("amplitude") / bp["A"], minus.column("F") / bp["F"]]
    mirror = mirror[mirror[:, 1] <= other[:, 1].max()]
    assert len(mirror) >= 10
    for q in mirror:
        assert _distance(q, other) < 2e-3 * travelled
    p = plus.points[-1]
    problem = plus.context["holder"]["by_size"][p.u.size]
    x, omega, _ = problem.state(p.u, p.lam)
    coeffs = np.asarray(x).reshape(-1, system.n_dof)
    # the new branch carries even harmonics, mostly harmonic 2 of mode 2
    assert basis.asymmetry(coeffs, omega) > 0.1
    e = basis.energy(coeffs, omega)
    e[1::2] = 0.0  # keep the even (symmetry-breaking) harmonics only
    k, j = np.unravel_index(np.argmax(e), e.shape)
    assert (k, basis.names[j]) == (2, "w2")


@pytest.fixture(scope="module")
def backbone48():
    with threadpool_limits(limits=1):
        return RUN.run_backbone(0.5, 48, 8, 0.02, 30)


def test_fold_moves_towards_the_origin_under_refinement(backbone24, backbone48):
    """The FE detuning delta3 = O(h^2) sets where the 1:3 resonance is met: not converged."""
    _, rec24 = backbone24
    _, rec48 = backbone48
    lp24, lp48 = RUN.key_points(rec24)["LP"], RUN.key_points(rec48)["LP"]
    # A_LP ~ delta3^(1/2) ~ h and F_LP - F0 ~ delta3 ~ h^2 at small amplitude; at these
    # amplitudes the observed ratios are 1.75 and 2.65 (docs/stability.md)
    assert lp24["A"] / lp48["A"] > 1.5
    assert (lp24["F"] - rec24["F0"]) / (lp48["F"] - rec48["F0"]) > 2.5
    # O(h^2) detuning (measured ratio 4.015 for h -> h/2)
    assert rec24["detuning"][3] / rec48["detuning"][3] == pytest.approx(4.0, rel=0.02)


@pytest.mark.regression
def test_regression_pin_fold_48_elements(backbone48):
    """docs/theory.md: the 48-element fold at A/L = 0.0077788 (this code's value)."""
    assert RUN.key_points(backbone48[1])["LP"]["A"] == pytest.approx(0.0077787618, rel=1e-6)


@pytest.mark.slow
def test_quick_study_writes_archive_table_and_plots(tmp_path):
    mp = _steps_of_the_study()  # the study's table (see _steps_of_the_study)
    try:
        branches, records = RUN.main(**RUN.QUICK, out=tmp_path)
    finally:
        mp.undo()
    for name in ("bifurcations.h5", "convergence.csv", "convergence.txt", "backbones.png",
                 "convergence.png"):
        assert (tmp_path / name).stat().st_size > 0
    tables = cb.load(tmp_path / "bifurcations.h5")
    main = [t for t in tables.values() if t.settings.get("study_role") == "main"]
    assert len(main) == 1 and main[0].special("BP")
    secondary = [t for t in tables.values() if t.settings.get("study_role") == "secondary"]
    assert secondary and all(t.settings["study_parent"] == main[0].name for t in secondary)
    assert max(np.nanmax(t["asymmetry"]) for t in secondary) > 0.1
    with open(tmp_path / "convergence.csv") as f:
        rows = list(csv.DictReader(f))
    # 12 elements: no special point up to A/L = 0.02; 24 elements, H = 8: BPs and the fold
    assert {r["label"] for r in rows if r["n_elements"] == "12"} == {"none"}
    assert {"BP", "LP"} <= {r["label"] for r in rows if (r["n_elements"], r["H"]) == ("24", "8")}
