"""``contband reproduce``: the report holds every quoted number, a failed or killed
section loses nothing finished, and the formulations section measures what [KL09] §4.2
claims (the sections' own numbers: tests/test_paper_*.py)."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest

import contband as cb
from contband.cli import main
from contband.io.archive import read
from contband.paper import reproduce as rp
from contband.paper.context import Context
from contband.paper.quotes import QUOTES
from contband.paper.results import Section, Value


def _fake_sections(monkeypatch, **behaviour):
    """Install fake section modules ``name -> run`` in place of the real ones."""
    monkeypatch.setattr(rp, "SECTIONS", tuple(behaviour))
    for name, run in behaviour.items():
        mod = types.ModuleType(f"contband.paper.{name}")
        mod.run = run
        monkeypatch.setitem(sys.modules, f"contband.paper.{name}", mod)


def _good(ctx: Context) -> Section:
    import logging
    import warnings

    for tol in (1e-4, 2e-5):
        logging.getLogger("contband").warning("LP located only to %g of the step", tol)
    warnings.warn("a loose end", cb.ContbandWarning, stacklevel=1)
    br = cb.backbone(cb.Duffing(k3=1.0), (0.01, 1.0), harmonics=3)
    ax = __import__("contband.plotting", fromlist=["new_axes"]).new_axes()
    ax.plot([0, 1], [0, 1])
    sec = Section("good", "A good section", branches=[br],
                  values={"fig2_F0_air": Value(0.25, "12 elements, fluid level 1",
                                               "the domain")},
                  figures=[(ctx.figure(ax, "good.png"), "a line")])
    sec.tables.append("| a |\n|---|\n| 1 |")
    return sec


def _bad(ctx: Context) -> Section:
    raise cb.NoSolutionError("no periodic solution here")


def _buggy(ctx: Context) -> Section:
    return {}["missing"]


def test_report_lists_every_quote_and_keeps_going_after_a_failure(tmp_path, monkeypatch,
                                                                  capsys):
    _fake_sections(monkeypatch, good=_good, bad=_bad, buggy=_buggy)
    lines = []
    done = rp.reproduce("quick", tmp_path / "out", log=lines.append)
    report, failures = done.report, done.failures
    assert [s.name for s in done.sections] == ["good"]
    assert set(failures) == {"bad", "buggy"}
    assert "NoSolutionError: no periodic solution here" in failures["bad"]
    assert "internal error KeyError" in failures["buggy"]
    text = report.read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| §") or ln.startswith("| Fig")
            or ln.startswith("| Table")]
    assert len(rows) == len(QUOTES)  # every quote has its row, computed or not
    row = next(ln for ln in rows if "one fifth" in ln)
    # the paper's "about one fifth" is its own F(0) = 0.221 (the Fig. 7 limit)
    assert "| 0.25 |" in row and "+13.1 %" in row and "12 elements, fluid level 1" in row
    assert "`bad`: NoSolutionError" in text and "![a line](good.png)" in text
    assert (tmp_path / "out" / "good.png").stat().st_size > 1000
    tables = cb.load(tmp_path / "out" / "reproduce.h5")
    assert list(tables) == ["good:backbone"]
    values = json.loads((tmp_path / "out" / "values.json").read_text())
    assert values["values"]["good"]["fig2_F0_air"]["value"] == 0.25
    assert any("section good done" in ln and "3 library warnings" in ln for ln in lines)
    # the warnings are in the report, grouped, not on the terminal
    assert "- 2 x LP located only to 0.0001 of the step" in text
    assert "- 1 x ContbandWarning: a loose end" in text
    assert capsys.readouterr().err == ""


def test_an_interrupted_run_keeps_the_finished_sections(tmp_path, monkeypatch):
    def interrupted(ctx):
        raise KeyboardInterrupt

    _fake_sections(monkeypatch, good=_good, interrupted=interrupted)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce("quick", tmp_path, log=lambda line: None)
    assert "A good section" in (tmp_path / "report.md").read_text()
    arc = read(tmp_path / "reproduce.h5")  # readable, with the finished branch
    assert "good:backbone" in arc.branches


def test_cli_refuses_an_output_folder_holding_a_foreign_archive(tmp_path, monkeypatch,
                                                               capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "reproduce.h5").write_text("notes\n")
    assert main(["reproduce", "--quick", "--out", "d"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("contband: error:") and len(err.splitlines()) == 1
    assert (tmp_path / "d" / "reproduce.h5").read_text() == "notes\n"


def test_cli_runs_the_sections_asked_for(tmp_path, monkeypatch, capsys):
    _fake_sections(monkeypatch, good=_good, bad=_bad)
    assert main(["reproduce", "--quick", "--sections", "good", "--out",
                 str(tmp_path / "r"), "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'r' / 'report.md'}"
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "r"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "contband: error: section bad did not finish: NoSolutionError" in err


@pytest.mark.slow
def test_formulations_quick(tmp_path):
    """[KL09] Figs. 4-5 at fluid level 0: the exact reformulations agree to round-off, the
    paper's diagonal modal damping differs by about 1 %, the static correction wins."""
    from contband.paper import formulations
    from contband.plotting import figure_problems

    drawn: list = []
    sec = formulations.run(Context(mode="quick", out=tmp_path, log_to=lambda line: None,
                                   keep=drawn))
    v = sec.values
    # measured 8.5e-13 % (modal vs decomposed, no radiation) and 3.6e-11 % (radiation)
    assert v["fig4_error_no_radiation"].value < 1e-10
    none, rad = sec.data["errors"]["none"], sec.data["errors"]["all"]
    assert np.nanmax(np.abs(rad["modal"][1])) < 1e-8
    assert 0.3 < v["fig4_max_error"].value < 3.0  # measured 1.07 %: an approximation
    assert v["n_fluid"].value == 652 and v["n_structure"].value == 22
    assert v["t_full"].value is None and "--quick" in v["t_full"].note
    for name, _ in sec.figures:
        assert (tmp_path / name).stat().st_size > 5000
    for name, fig in drawn:
        assert figure_problems(fig) == [], name
    # the exact reformulations' round-off is drawn as points: joined by lines, the noise
    # read as a zigzag (the default run's 1e-14 ... 1e-11 near B)
    left = dict(drawn)["fig4.png"].axes[0]
    off = [ln for ln in left.get_lines() if "round-off" in ln.get_label()]
    assert len(off) >= 2 and all(ln.get_linestyle() == "None" for ln in off)  # quick: modal
    assert np.isfinite(none["modal"][1]).all() and none["modal"][1].size >= 8
    # Fig. 4 is drawn in the reference's arclength order (no zigzag between crossings)
    for rad in ("none", "all"):
        for _, (_, _, s) in sec.data["errors"][rad].items():
            assert np.all(np.diff(s) > 0)
    # Fig. 5 compares like quantities: each truncated model's own linear F, peak and fold;
    # without the static correction the error falls with the number of modes (quick:
    # 10 and 50 modes at level 0, measured +105 % and +40 % on the linear F)
    rows = {(r["modes"], r["static_correction"]): r for r in sec.data["truncated"]}
    assert rows[10, "no"]["error_F_linear"] > rows[50, "no"]["error_F_linear"] > 10
    assert abs(rows[10, "yes"]["error_F_peak"]) < 0.05  # with it: 8.6e-3 % (measured)
    # Table 1's direct condensation is timed on its first points and extrapolated per
    # residual evaluation (its cost: sparse LUs per new frequency): the premise is that it
    # takes the reduced basis's steps, evaluation for evaluation (the --full run: 177 = 177
    # on 30 points; 1446 against 1458 on the whole curve, with the amplitude crossings)
    d = sec.data["direct"]
    assert d["evaluations"] == sec.data["reduced_same_evaluations"] > d["points"]
    assert d["total_evaluations"] > d["evaluations"]
    assert d["cpu_total"] == pytest.approx(sec.data["direct_cpu"] / d["evaluations"]
                                           * d["total_evaluations"], rel=1e-12)


def _archive_section(ctx: Context) -> Section:
    """A section like the reproduction's: a surface streamed by ctx.runner, a backbone and
    a parameter continuation, each a finished branch."""
    surf = cb.surface(cb.VacuumString(n_elements=4), [0.0, 0.4, 0.8], (0.0, 0.004),
                      name="vac", runner=ctx.runner("surface_vac"), harmonics=3)
    surf.settings["group"] = "surface_vac"
    bb = cb.backbone(cb.VacuumString(n_elements=4, velocity=0.3), (0.0, 0.004), harmonics=3)
    bb.settings["archived_dofs"] = 2  # as the fully coupled band: only the string's DOFs
    sweep = cb.parameter_continuation(cb.VacuumString(n_elements=4), "velocity", (0.0, 0.5),
                                      amplitude=0.003, harmonics=3)
    return Section("arch", "An archive", branches=[surf.archive_branches()[0], bb, sweep])


@pytest.mark.parametrize("keep", [False, True])
def test_finished_branches_are_archived_without_states_unless_asked(tmp_path, monkeypatch,
                                                                    keep):
    _fake_sections(monkeypatch, arch=_archive_section)
    rp.reproduce("quick", tmp_path, log=lambda line: None, keep_states=keep)
    a = read(tmp_path / "reproduce.h5")
    t = a.branches["arch:backbone"]
    assert len(t) > 5 and t.coefficients is not None  # what a finished branch needs
    assert np.isfinite(t.columns["F"]).all() and t.status == "REACHED_END"
    assert (t.record.points[0]["u"] is not None) == keep
    assert t.coefficients.shape[1:] == (7, 6 if keep else 2)  # 2H + 1 = 7 rows
    if not keep:
        with pytest.raises(cb.ArchiveFormatError, match="no stored states"):
            t.to_branch()
    # the surface's backbones keep theirs: the surfaces section is rebuilt from them
    assert all(b.record.points[0]["u"] is not None
               for b in a.surfaces["surface_vac"].branches.values())


def test_plot_draws_every_plottable_name_that_info_lists(tmp_path, monkeypatch, capsys):
    _fake_sections(monkeypatch, arch=_archive_section)
    rp.reproduce("quick", tmp_path, log=lambda line: None)
    path = str(tmp_path / "reproduce.h5")
    assert main(["info", path]) == 0
    out = capsys.readouterr().out
    listed = out.split("plottable (contband plot")[1].splitlines()[1:]
    names = [ln.strip().split(": ", 1)[0] for ln in listed if ln.startswith("    ")]
    # the surface (index branch and group), its backbones, the backbone, the sweep
    assert {"arch:backbone", "arch:velocity_at_amplitude", "arch:vac:surface",
            "surface_vac"} <= set(names)
    assert sum(n.startswith("surface_vac/") for n in names) == 3
    for k, name in enumerate(names):
        png = tmp_path / f"p{k}.png"
        assert main(["plot", path, "--branch", name, "--out", str(png)]) == 0, name
        assert png.stat().st_size > 10_000, name
    capsys.readouterr()
    assert main(["plot", path, "--branch", "nope", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("contband: error: --branch nope") and len(err.splitlines()) == 1
    # without --branch: every branch with points (the surface's index branch has none)
    assert main(["plot", path, "--out", str(tmp_path / "all.png")]) == 0
    # the script that does the same for a real archive (studies/reproduce_archive)
    import importlib.util
    import pathlib

    here = pathlib.Path(__file__).resolve().parents[1] / "studies" / "reproduce_archive"
    spec = importlib.util.spec_from_file_location("plot_every_branch",
                                                  here / "plot_every_branch.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.listed(tmp_path / "reproduce.h5") == names
    capsys.readouterr()
    assert script.main([path, "--out", str(tmp_path / "plots")]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == (f"{len(names)} plottable names, "
                                                        f"{len(names)} drawn")


def test_params_and_the_model_agree_on_the_fluid_mesh_sizes(capsys):
    """``contband params band`` quotes the level-1 sizes of both mesh families."""
    import re

    assert main(["params", "band"]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.startswith("fluid_mesh"))
    graded, paper = (int(n) for n in re.findall(r"(\d+) DOFs", line)[:2])
    assert graded == cb.BandInAir().n_fluid == 3856
    assert paper == cb.BandInAir(fluid_mesh="paper").n_fluid == 2872


def test_context_map_runs_independent_cases_by_name_and_stops_on_a_failure(tmp_path):
    """Context.map: results by case name, a line per finished case, the same results on 2
    workers, and a failed case stops the section naming it."""
    from contband._core.errors import ContbandError
    from contband.paper.convergence import p1_string_frequency

    cases = [(f"{n} el.", p1_string_frequency, {"n_elements": n}) for n in (48, 12, 24)]
    for workers in (1, 2):
        lines: list[str] = []
        ctx = Context(mode="quick", out=tmp_path, log_to=lines.append,
                      execution={"workers": workers})
        done = ctx.map("study", cases)
        assert done == {name: p1_string_frequency(**kw) for name, _, kw in cases}
        assert f"study: 3 cases, {workers} worker(s)" in lines[0]
        assert sum(" done (" in ln for ln in lines) == 3 and "(3/3, " in lines[-1]
    ctx = Context(mode="quick", out=tmp_path, log_to=lambda line: None,
                  execution={"retries": 0})
    with pytest.raises(ContbandError, match=r"study: 0 el\. failed: ZeroDivisionError"):
        ctx.map("study", [("12 el.", p1_string_frequency, {"n_elements": 12}),
                          ("0 el.", p1_string_frequency, {"n_elements": 0})])
    assert ctx.map("study", []) == {}


def test_the_interrupt_line_names_only_what_the_run_kept(tmp_path):
    """The archive is written with the first branch: a run interrupted after sections
    without branches (or before any) does not claim one."""
    from contband.cli.reproduce import _kept

    assert _kept(tmp_path) == "no section finished; run the command again"
    (tmp_path / "report.md").write_text("# report")
    assert _kept(tmp_path) == (f"{tmp_path}/report.md keeps the sections that finished; "
                               "run the command again for the others")
    (tmp_path / "reproduce.h5").write_bytes(b"")
    assert _kept(tmp_path).startswith(f"{tmp_path}/report.md and {tmp_path}/reproduce.h5 "
                                      "keep the sections that finished")
