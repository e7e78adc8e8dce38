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


def test_a_crawl_ends_as_a_stall():
    """15 regular points with steps below 1 % of the largest step end the branch."""
    control = HarmonicControl.fixed(3)
    mon = Monitor(Limits(), control, 0.1, {})
    branch = Branch()

    def point(ds):
        p = Point(np.zeros(3), 0.0, np.zeros(4), ds=ds)
        p.data.update(amplitude=1.0, F=1.0)
        return p

    class Problem:  # what the diagnosis needs
        hb = cb.HarmonicBalance(cb.Duffing(), 1)

        def state(self, u, lam):
            return np.array([0.0, 1.0, 0.0]), 1.0, 0.0

        def hb_at(self, lam):
            return self.hb

    verdicts = [mon.check(point(ds), Problem(), branch)
                for ds in [0.3] + [1e-3] * 14]
    assert all(v is None for v in verdicts)
    status, reason = mon.check(point(1e-3), Problem(), branch)
    assert status is cb.Status.STALLED and "15 steps in a row below 0.003" in reason
    assert mon.check(point(0.3), Problem(), branch) is None  # a normal step resets it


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

    class Problem:
        hb = cb.HarmonicBalance(cb.Duffing(), 1)

        def state(self, u, lam):
            return np.array([0.0, 1.0, 0.0]), 1.0, 0.0

        def hb_at(self, lam):
            return self.hb

    # a regular branch: rejections with steps that recover, and small steps without them
    steps = [(0.3, 0)] + [(0.05, 2)] * 3 + [(1e-3, 0)] * 5 + [(0.05, 3)]
    assert all(mon.check(point(*s), Problem(), branch) is None for s in steps)
    # a sharp fold: one or two small steps with rejections, then the step recovers
    assert mon.check(point(1e-3, 1), Problem(), branch) is None
    assert mon.check(point(1e-3, 1), Problem(), branch) is None
    # the third small step in a row with 8 failures over the last 10 points ends it
    status, reason = mon.check(point(1e-3, 1), Problem(), branch)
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
    assert "to go on: contband backbone string --set velocity=0.8 --quiet --resonance follow" \
        in out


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
