"""Internal resonances recognised and handled, budgets, and the one default (issue 16).

The reference with a closed form: two modes, omega_1 = 1 and omega_2 = R = 3.3, coupled by
the potential q1^4/4 + eps q1^3 q2. Below the resonance the backbone of mode 1 is the Duffing
backbone (exact by elliptic integrals); the 3rd harmonic drives mode 2 where 3 omega reaches
omega_2, and the branch turns into a tongue locked at 3 omega = omega_2 that folds.
"""

import numpy as np
import pytest

import contband as cb
from contband import Parameter, System
from contband.analyses.limits import Limits, Monitor
from contband.analyses.resonance import diagnose
from contband.analyses.tracer import HarmonicControl
from contband.continuation.branch import Branch, Point
from contband.references import duffing_backbone_frequency

R = 3.3


class OneToThree(System):
    """q1'' + q1 + q1^3 + 3 eps q1^2 q2 = 0, q2'' + R^2 q2 + eps q1^3 = 0 (modal coordinates)."""

    name = "one_to_three"
    parameters = (Parameter("eps", 0.05), Parameter("r", R))
    n_dof = 2

    def mass(self):
        return np.eye(2)

    def damping(self):
        return np.zeros((2, 2))

    def stiffness(self):
        return np.diag([1.0, self.p["r"] ** 2])

    def nonlinear_force(self, q, qd):
        e, q1, q2 = self.p["eps"], q[:, 0], q[:, 1]
        return np.column_stack([q1**3 + 3 * e * q1**2 * q2, e * q1**3])

    def nonlinear_tangent(self, q, qd):
        e, q1, q2 = self.p["eps"], q[:, 0], q[:, 1]
        c = 3 * e * q1**2
        return np.column_stack([3 * q1**2 + 6 * e * q1 * q2, c, c, np.zeros_like(q1)]), None


@pytest.fixture(scope="module")
def ended():
    return cb.backbone(OneToThree(), (0.01, 1.0))


def test_the_fold_of_a_1_to_3_resonance_is_found_named_and_ends_the_backbone(ended):
    b = ended
    assert b.status is cb.Status.INTERNAL_RESONANCE and b.status.conclusive
    lp = b.points[-1]
    assert lp.label == "LP" and b.special("BP")  # the branch point of the tongue before it
    res = b.settings["resonance"]
    assert (res["harmonic"], res["mode"], res["own_mode"]) == (3, 2, 1)
    assert "harmonic 3 drives mode 2" in b.message and "resonance='follow'" in b.message
    # the tongue is locked at 3 omega = omega_2: measured 1.1e-5 at eps = 0.05 (O(eps^2))
    assert abs(3 * lp.data["frequency"] / R - 1) <= 1e-3
    # below the resonance: the exact Duffing backbone of mode 1 (measured 4.1e-6 where
    # 3 omega < 0.95 omega_2; the coupling adds O(eps^2))
    w, a = b.column("frequency"), b.column("amplitude")
    below = 3 * w < 0.95 * R
    assert below.sum() >= 10
    assert np.max(np.abs(w[below] / duffing_backbone_frequency(a[below]) - 1)) <= 4e-4
    # the branch enters the tongue where the uncoupled Duffing frequency reaches omega_2 / 3
    # (measured 2.9e-4 at the first point within 0.1 % of it)
    a_star = a[np.flatnonzero(3 * w >= 0.999 * R)[0]]
    assert abs(3 * duffing_backbone_frequency(a_star) / R - 1) <= 3e-2


@pytest.mark.parametrize("eps", [0.2, 0.05])
def test_the_fold_tends_to_the_resonance_as_eps_squared(eps):
    # measured |3 omega_LP / omega_2 - 1| = 1.8e-4 (eps = 0.2), 1.1e-5 (0.05): 4.5 eps^2
    b = cb.backbone(OneToThree(eps=eps), (0.01, 1.0))
    assert b.status is cb.Status.INTERNAL_RESONANCE
    assert abs(3 * b.points[-1].data["frequency"] / R - 1) <= 10 * eps**2


def test_without_the_step_check_the_tongue_is_jumped(monkeypatch, ended):
    # the fix: a step whose growing 3rd harmonic arrives with the other sign is retried;
    # without it the backbone jumps over the tongue and reaches the end with no fold
    import contband.analyses.tracer as tracer

    monkeypatch.setattr(tracer, "resonance_jump", lambda *a: None)
    b = cb.backbone(OneToThree(), (0.01, 1.0))
    assert b.success and not b.special("LP") and len(b) < len(ended)


def test_follow_goes_on_beyond_the_fold(ended):
    b = cb.backbone(OneToThree(), (0.01, 1.0), resonance="follow", max_points=len(ended) + 15)
    (i, lp), = [(i, p) for i, p in b.special("LP")][:1]
    assert i < len(b) - 5 and lp.data["amplitude"] == pytest.approx(
        ended.points[-1].data["amplitude"], rel=1e-9)
    with pytest.raises(cb.ParameterError, match="resonance must be 'end' or 'follow'"):
        cb.backbone(OneToThree(), (0.01, 1.0), resonance="stop")


def test_diagnosis_projects_on_the_linear_modes():
    # a solution whose 3rd harmonic lies in mode 2: named whatever the frequencies say
    X = np.zeros((7, 2))
    X[1] = [1.0, 0.0]  # cos(tau) in mode 1
    X[5] = [0.001, 0.2]  # cos(3 tau): mostly mode 2
    res = diagnose(OneToThree(), X, 1.05)
    assert (res.harmonic, res.mode, res.own_mode) == (3, 2, 1) and res.internal
    assert res.frequency == pytest.approx(3.15) and res.mode_frequency == pytest.approx(R)
    X[5] = [0.2, 0.0]  # the 3rd harmonic of mode 1 itself: not an internal resonance
    assert not diagnose(OneToThree(), X, 1.05).internal


def test_budgets_end_a_branch_cleanly():
    s = cb.Duffing(k3=1.0)
    b = cb.backbone(s, (0.01, 10.0), tol=1e-6, h_max=5)
    assert b.status is cb.Status.MAX_HARMONICS and not b.status.conclusive
    assert b.points[-1].data["accuracy_flag"] == 1 and b.points[-1].data["harmonics"] == 5
    assert "h_max = 5" in b.message and b.points[-1].data["amplitude"] < 10.0
    t = cb.backbone(OneToThree(eps=0.02), (0.01, 1.0), max_seconds=1e-3)
    assert t.status is cb.Status.MAX_SECONDS and len(t) >= 1 and "max_seconds" in t.message
    r = cb.forced_response(cb.Duffing(c=0.05, force=0.1), (0.5, 2.0), max_seconds=1e-3)
    assert r.status is cb.Status.MAX_SECONDS
    for kw, msg in [(dict(h_max=0), "h_max must be an integer >= 1"),
                    (dict(h_max=3), "h_max must be >= h_min = 4"),
                    (dict(max_seconds=-1), "max_seconds must be a finite number > 0"),
                    (dict(harmonics=9, h_max=6), "applies to an adaptive count only")]:
        with pytest.raises(cb.ParameterError, match=msg):
            cb.backbone(s, (0.01, 1.0), **kw)


def test_the_harmonic_budget_names_what_needed_the_harmonics():
    """At ``MAX_HARMONICS`` with no resonance at the point, the last one H was raised for."""
    mon = Monitor(Limits(), HarmonicControl(h_max=8), 0.1, {})
    branch = Branch()
    branch.settings["resonances"] = [{"harmonic": 7, "mode": 2, "index": 12}]
    p = Point(np.zeros(3), 0.0, np.zeros(4), ds=0.1)
    p.data.update(amplitude=1.0, F=1.0, harmonics=8, accuracy_flag=1, error_estimate=2e-4,
                  _resonance=None)
    status, reason = mon.check(p, _Fake(), branch)
    assert status is cb.Status.MAX_HARMONICS
    assert "with h_max = 8 harmonics" in reason
    assert "H was last raised for harmonic 7 driving mode 2 (point 12)" in reason


def test_a_crawl_ends_as_a_stall():
    """15 regular points with steps below 1 % of the largest step end the branch."""
    control = HarmonicControl.fixed(3)
    mon = Monitor(Limits(), control, 0.1, {})
    branch = Branch()

    def point(ds):
        p = Point(np.zeros(3), 0.0, np.zeros(4), ds=ds)
        p.data.update(amplitude=1.0, F=1.0)
        return p

    verdicts = [mon.check(point(ds), _Fake(), branch)
                for ds in [0.3] + [1e-3] * 14]
    assert all(v is None for v in verdicts)
    status, reason = mon.check(point(1e-3), _Fake(), branch)
    assert status is cb.Status.STALLED and "15 steps in a row below 0.003" in reason
    assert mon.check(point(0.3), _Fake(), branch) is None  # a normal step resets it


def test_a_step_cut_by_a_failing_corrector_ends_as_a_stall():
    """Three small steps in a row with 8 rejected steps over the last 10 points end it.

    (The string at V = 0.8 followed beyond its fold: 11 failures over 10 points and the
    step down to 0.5 % of the largest, point 85, where it used to crawl to ds_min.)
    """
    mon = Monitor(Limits(), HarmonicControl.fixed(3), 0.1, {})
    branch = Branch()

    def point(ds, rejected):
        p = Point(np.zeros(3), 0.0, np.zeros(4), ds=ds)
        p.data.update(amplitude=1.0, F=1.0, _rejected=rejected)
        return p

    # a regular branch: rejections with steps that recover, and small steps without them
    steps = [(0.3, 0)] + [(0.05, 2)] * 3 + [(1e-3, 0)] * 5 + [(0.05, 3)]
    assert all(mon.check(point(*s), _Fake(), branch) is None for s in steps)
    # a sharp fold: one or two small steps with rejections, then the step recovers
    assert mon.check(point(1e-3, 1), _Fake(), branch) is None
    assert mon.check(point(1e-3, 1), _Fake(), branch) is None
    # the third small step in a row with 8 failures over the last 10 points ends it
    status, reason = mon.check(point(1e-3, 1), _Fake(), branch)
    assert status is cb.Status.STALLED and "failed 8 times over the last 10 points" in reason
    with pytest.raises(cb.ParameterError, match="stall_failures"):
        Limits(stall_failures=0)


def test_every_analysis_defaults_to_the_contract():
    duff = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    resp = cb.forced_response(duff, (0.5, 2.5))
    assert resp.settings["adaptive"] and resp.settings["tol"] == 1e-4
    assert resp.settings["accuracy"]["met"]
    ref = cb.forced_response(duff, (0.5, 2.5), harmonics=15)
    for label in ("AM", "LP"):
        for (_, p), (_, q) in zip(resp.special(label), ref.special(label), strict=True):
            # the contract; measured 4.2e-8 (frequencies) and 3.0e-6 (amplitudes)
            assert abs(p.lam / q.lam - 1) <= 1e-4
            assert abs(p.data["amplitude"] / q.data["amplitude"] - 1) <= 1e-4
    folds = cb.fold_continuation(resp, "force", (0.03, 0.5), report_at=(0.3,))
    assert folds.settings["adaptive"] and folds.settings["accuracy"]["met"]
    at = sorted(p.u[-1] for _, p in folds.special("UZ"))
    lps = sorted(p.lam for _, p in cb.forced_response(
        cb.Duffing(c=0.1, k3=1.0, force=0.3), (0.5, 2.5), harmonics=15).special("LP"))
    assert np.max(np.abs(np.array(at) / np.array(lps) - 1)) <= 1e-4  # measured 8.5e-8
    fixed = cb.forced_response(duff, (0.5, 2.5), harmonics=5)
    acc = fixed.settings["accuracy"]
    assert not acc["checked"] and acc["fixed_harmonics"] == 5
    assert acc["note"].startswith("fixed H = 5 with no tolerance")
    from contband.cli._common import summary

    assert "[fixed H = 5, no tolerance]" in summary(fixed, 0.1).splitlines()[0]
    assert "no tolerance" not in summary(resp, 0.1).splitlines()[0]


def test_cli_backbone_at_an_internal_resonance_exits_0_with_the_command_to_go_on(capsys):
    from contband.cli import main

    rc = main(["backbone", "string", "--set", "velocity=0.8", "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "harmonic 5 drives mode 4" in out and "grid-scale" in out
    # mode 4 is a mode of the 12-element mesh: the way on is the finer mesh (on which the
    # backbone has no fold, below), following the fold is the other option
    assert "refine it (n_elements=24, CLI --set n_elements=24)" in out
    assert "--resonance follow" in out
    assert "to go on: contband backbone string --set velocity=0.8 --quiet --set " \
        "n_elements=24" in out


def test_a_grid_scale_mode_taking_the_branch_over_ends_it_and_a_finer_mesh_passes():
    """The string at V = 0.8 followed beyond its fold (issue 16, item 3).

    On 12 elements the 5th harmonic drives mode 4, a grid-scale mode of the mesh; followed
    beyond the fold, the harmonic grows until it carries more of the motion than the
    first (it then converged onto a singular point, where the branch used to end STALLED
    after 88 points, 10.4 s CPU). Now it ends where the mode of the mesh takes the branch
    over: 58 points, 5.1 s. On 24 elements the backbone has no fold: it reaches A/L = 0.01
    in 27 points (measured; 48 elements likewise).
    """
    followed = cb.backbone(cb.VacuumString(velocity=0.8), (0.0, 0.01), resonance="follow")
    assert followed.status is cb.Status.INTERNAL_RESONANCE
    res = followed.settings["resonance"]
    assert (res["harmonic"], res["mode"], res["grid_scale"]) == (5, 4, True)
    assert res["share"] > 1.0 and followed.special("LP") and len(followed.special("BP")) == 2
    assert "mode 4 of the mesh has taken the branch over" in followed.message
    assert followed.settings["go_on"] == ["--set", "n_elements=24"]
    assert len(followed) < 70  # measured 58 (the stall came at 88)
    finer = cb.backbone(cb.VacuumString(velocity=0.8, n_elements=24), (0.0, 0.01))
    assert finer.status is cb.Status.REACHED_END
    assert not finer.special("LP") and not finer.special("BP")


class _Fake:
    """What the monitor's rules need of a problem (a solution with one harmonic)."""

    hb = cb.HarmonicBalance(cb.Duffing(), 1)

    def state(self, u, lam):
        return np.array([0.0, 1.0, 0.0]), 1.0, 0.0

    def hb_at(self, lam):
        return self.hb


def _diagnosed(label, harmonic=3, grid_share=0.8, share=0.2, grid_scale=False):
    """A recorded point whose diagnosis is given (cached where the monitor keeps it)."""
    from contband.analyses.resonance import Resonance

    p = Point(np.zeros(3), 0.0, np.zeros(4), ds=0.1, label=label)
    p.data.update(amplitude=1.0, F=1.0, harmonics=32, _resonance=Resonance(
        harmonic, 2, 1, share, 1.8, 2.5, grid_scale, grid_share, "n_elements=24"))
    return p


@pytest.mark.parametrize("change, ends", [
    ({}, True),
    ({"grid_share": 0.1}, False),  # a resolved harmonic: branch points of the model
    ({"grid_share": 0.1, "grid_scale": True}, True),  # the mode is one of the mesh
    ({"share": 1e-3}, False),  # a grid-scale harmonic too weak to matter
    ({"harmonic": 5}, False),  # the branch points name another harmonic
])
def test_a_cluster_of_branch_points_at_an_unresolved_harmonic_ends_the_branch(change, ends):
    """3 branch points within 20 points, each at the same unresolved harmonic, end it.

    (The band in air at V = 1.4 on 12 elements below the rotating wave's amplitude.)
    """
    from contband.analyses.limits import CLUSTER_BPS, CLUSTER_WINDOW

    mon = Monitor(Limits(), HarmonicControl(), 0.1, {})
    branch = Branch()
    bp_at = {3, 9}
    for i in range(CLUSTER_WINDOW - 1):
        p = _diagnosed("BP", **change) if i in bp_at else _diagnosed("")
        assert mon.check(p, _Fake(), branch) is None
        branch.points.append(p)
    assert len(bp_at) == CLUSTER_BPS - 1
    last_bp = _diagnosed("BP")  # the third: the rule looks at regular points only
    assert mon.check(last_bp, _Fake(), branch) is None
    branch.points.append(last_bp)
    verdict = mon.check(_diagnosed(""), _Fake(), branch)
    if not ends:
        assert verdict is None
        return
    status, reason = verdict
    assert status is cb.Status.INTERNAL_RESONANCE
    assert reason.startswith("3 branch points in the last 20 points, each with harmonic 3 "
                             "unresolved")
    assert "refine it (n_elements=24, CLI --set n_elements=24)" in reason
    assert "CLI --switch-at BP1" in reason and mon.go_on == ["--set", "n_elements=24"]
    # a fixed harmonic count promises no convergence: the same points are traced on
    fixed = Monitor(Limits(), HarmonicControl.fixed(32, tol=1e-4), 0.1, {})
    assert all(fixed.check(p, _Fake(), branch) is None for p in branch.points)


def test_two_branch_points_or_a_window_passed_end_nothing():
    """Branch points further apart than the window, or only two in it, are the model's."""
    mon = Monitor(Limits(), HarmonicControl(), 0.1, {})
    branch = Branch()
    for i in range(60):  # a branch point every 10 points: never 3 in a window of 20
        assert mon.check(_diagnosed("BP" if i % 10 == 0 else ""), _Fake(), branch) is None


@pytest.mark.parametrize("grid_scale, share, control, ends", [
    (True, 1.2, HarmonicControl(), True),
    (False, 1.2, HarmonicControl(), False),  # a mode of the model: a tongue, followed
    (True, 0.8, HarmonicControl(), False),  # the branch's own mode still carries it
    (True, 1.2, HarmonicControl.fixed(3, tol=1e-4), False),  # no contract: traced as asked
])
def test_a_mode_of_the_mesh_taking_the_branch_over(grid_scale, share, control, ends):
    """The takeover rule on a solution whose 3rd harmonic is ``share`` times the first."""
    from contband.analyses.resonance import Resonance

    class Problem(_Fake):
        hb = cb.HarmonicBalance(cb.Duffing(), 3)

        def state(self, u, lam):
            x = np.zeros(7)
            x[1], x[5] = 1.0, share
            return x, 1.0, 0.0

    p = Point(np.zeros(3), 0.0, np.zeros(4), ds=0.1)
    p.data.update(amplitude=1.0, F=1.0, harmonics=3, _resonance=Resonance(
        3, 4, 1, share, 2.1, 1.9, grid_scale, 0.1, "n_elements=24"))
    verdict = Monitor(Limits(resonance="follow"), control, 0.1, {}).check(p, Problem(),
                                                                          Branch())
    assert (verdict is not None) == ends
    if ends:
        assert verdict[0] is cb.Status.INTERNAL_RESONANCE
        assert "mode 4 of the mesh has taken the branch over from mode 1" in verdict[1]


@pytest.mark.slow
def test_the_supercritical_band_ends_at_its_clusters_of_mesh_resonances():
    """``contband backbone band --set velocity=1.4 --start rotating-wave`` (issue 16).

    12 elements, harmonics="auto": before, 236 points, 161 s CPU, both legs MAX_HARMONICS
    after wandering through 17 and 4 branch points with up to 32 harmonics; now both legs
    end at their first cluster (measured 62 points, 18.7 s CPU: A/L = 0.00457, harmonic 3,
    and 0.00899, harmonic 5).
    """
    b = cb.backbone(cb.BandInAir(velocity=1.4), (0.0, 0.01), start="rotating_wave")
    assert b.settings["ends"] == ["INTERNAL_RESONANCE", "INTERNAL_RESONANCE"]
    assert b.status is cb.Status.INTERNAL_RESONANCE and b.status.conclusive
    assert len(b) < 120 and len(b.special("BP")) >= 6
    assert b.message.count("a cluster of resonances with modes of the mesh") == 2
    assert b.settings["go_on"] == ["--set", "n_elements=24"]
    a = b.column("amplitude")
    assert 0.004 < a.min() < 0.0056 and a.max() < 0.01  # the first family on this mesh


def test_the_mesh_to_refine_and_the_grid_scale_share():
    from contband.analyses.resonance import grid_share, refinement

    s = cb.VacuumString(n_elements=12)
    assert refinement(s) == "n_elements=24"
    assert refinement(cb.KirchhoffString(n_modes=15)) == "n_modes=31"  # odd: mid-span DOF
    assert refinement(cb.Duffing()) == "" and np.isnan(grid_share(cb.Duffing(), np.ones(1)))
    x = np.linspace(0, 1, 13)[1:-1]
    z = np.zeros(s.n_dof, complex)
    z[s.w_dofs] = np.sin(np.pi * x)  # mode 1's shape: no grid-scale energy
    assert grid_share(s, z) < 1e-12
    z[s.w_dofs] = np.sin(11 * np.pi * x)  # the shortest wave of the mesh
    assert grid_share(s, z) == pytest.approx(1.0)
    u = z.copy()
    u[s.w_dofs[0] - 1::2] = 10.0  # mostly longitudinal: the transverse noise weighs 1 %
    assert grid_share(s, u) == pytest.approx(np.sum(np.sin(11 * np.pi * x) ** 2) / (
        np.sum(np.sin(11 * np.pi * x) ** 2) + 100 * x.size))

    class Band:  # a model that holds its string (a band in air): the string's DOFs first
        string = s

    assert grid_share(Band(), np.append(z, np.zeros(5))) == pytest.approx(1.0)


def test_the_command_to_go_on_replaces_a_parameter_it_sets():
    from contband.cli.trace import continue_hint

    b = Branch()
    b.status = cb.Status.INTERNAL_RESONANCE
    b.settings["go_on"] = ["--set", "n_elements=24"]
    argv = ["backbone", "string", "--set=velocity=0.8", "--set", "n_elements=12", "--quiet"]
    assert continue_hint(b, argv) == ("to go on: contband backbone string --set=velocity=0.8 "
                                      "--quiet --set n_elements=24")
    del b.settings["go_on"]
    assert continue_hint(b, argv).endswith("--quiet --resonance follow")


def test_a_joined_branch_says_how_both_legs_ended():
    from contband.analyses.branches import join

    def leg(status, reason=None):
        b = Branch(points=[Point(np.zeros(1), 0.0, np.ones(2))])
        b.status = status
        if reason:
            b.settings["reason"] = reason
        return b

    both = join(leg(cb.Status.INTERNAL_RESONANCE, "cluster"), leg(cb.Status.MAX_HARMONICS,
                                                                   "budget"))
    assert both.status is cb.Status.MAX_HARMONICS
    assert both.settings["reason"] == ("budget; the other way from the start: "
                                       "INTERNAL_RESONANCE, cluster")
    one = join(leg(cb.Status.INTERNAL_RESONANCE, "cluster"), leg(cb.Status.REACHED_END))
    assert one.status is cb.Status.INTERNAL_RESONANCE and one.settings["reason"] == "cluster"


@pytest.mark.slow
def test_surface_of_the_default_grid_exits_0(capsys):
    """``contband surface string --velocities 0:1.2:16 --amplitude 0:0.01`` (issue 16).

    Every backbone reaches A/L = 0.01 within the tolerance but V = 0.8, which ends at the
    fold of its 1:5 resonance with a grid-scale mode, in a few times the median time
    (measured 2.8 times: 3.3 s against 1.2 s, under load 13).
    """
    from contband.cli import main

    rc = main(["surface", "string", "--velocities", "0:1.2:16", "--amplitude", "0:0.01",
               "--quiet", "--workers", "1"])
    out = capsys.readouterr().out
    assert rc == 0, out
    rows = [ln.split() for ln in out.splitlines()[2:18]]
    status = {float(r[0]): r[6] for r in rows}
    assert status.pop(0.8) == "INTERNAL_RESONANCE"
    assert set(status.values()) == {"REACHED_END"}
    assert not any(len(r) > 7 for r in rows)  # no "(n points miss the tolerance)"
    times = np.array([float(r[5]) for r in rows])
    assert times.max() <= 5 * np.median(times)
    assert "to go on: contband backbone string --set=velocity=0.8" in out



def _jump(psi_rows, tangent, flip):
    """``resonance_jump`` on a backbone step.

    ``psi_rows``: ``{row: value}`` of the start's psi (x = e^lam psi); ``tangent``:
    ``{row or "lam": value}``; ``flip``: ``{row: value}`` of the new point's psi.
    """
    from contband.analyses.problems import Backbone
    from contband.analyses.resonance import resonance_jump
    from contband.discretizations.harmonic_balance import HarmonicBalance

    hb = HarmonicBalance(cb.Duffing(), 3)  # rows: a_0, a_1, b_1, a_2, b_2, a_3, b_3
    prob = Backbone(hb, 0, 1.0)
    u = np.zeros(hb.size + 2)
    u[hb.size] = 1.1  # omega
    for r, v in psi_rows.items():
        u[r] = v
    t = np.zeros(u.size + 1)
    for r, v in tangent.items():
        t[-1 if r == "lam" else r] = v
    new = u.copy()
    for r, v in flip.items():
        new[r] = v
    return resonance_jump(prob, Point(u=u, lam=np.log(0.3), tangent=t / np.linalg.norm(t)),
                          Point(u=new, lam=np.log(0.31), tangent=t))


@pytest.mark.parametrize("psi, tangent, flip, harmonic", [
    # a harmonic that grows along the tangent, then points the other way: a jump
    ({1: 1.0, 5: 0.1}, {5: 1.0}, {5: -0.1}, 3),
    ({1: 1.0, 5: 0.1}, {"lam": 1.0}, {5: -0.1}, 3),  # grows with the amplitude e^lam
    ({1: 1.0, 3: 0.1}, {3: 1.0}, {3: -0.1}, 2),
    # one that shrinks first passes through zero smoothly
    ({1: 1.0, 5: 0.1}, {5: -1.0}, {5: -0.1}, None),
    # the first harmonic carries the branch (its sign is the branch's phase)
    ({1: 1.0}, {1: 1.0}, {1: -1.0}, None),
], ids=["grows", "grows-with-the-amplitude", "second-harmonic", "shrinks-through-zero",
        "first-harmonic"])
def test_the_step_check_flags_a_growing_harmonic_that_changed_sign(psi, tangent, flip,
                                                                   harmonic):
    why = _jump(psi, tangent, flip)
    if harmonic is None:
        assert why is None
    else:
        assert why is not None and why.startswith(f"harmonic {harmonic} changed sign"), why
