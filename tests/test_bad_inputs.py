"""Every bad input gets one clear line, before any computation (issue 10).

The command line is driven in-process (``contband.cli.main``): each case must exit with
code 2, print exactly one line on stderr that starts with ``contband: error:``, name the
offending option or parameter, print no traceback, and leave the working directory
unchanged. The Python API must raise a :class:`contband.ContbandError` with a one-line
message. A few cases run the real command in a subprocess: Ctrl-C, a closed stdout.

The archive cases (``--out`` into a missing directory, onto a directory, with a wrong
extension, onto an existing file that is not an archive, ``--force``; ``contband.load`` of
a text, empty, truncated or missing file or a directory, a bad ``format_version``;
``write`` into a missing directory, ``write([])`` and ``write([br, br])``) go through
:func:`contband.io.check_output` and the archive reader.

The physics of the critical and supercritical speeds: ``backbone string --set velocity=1``
is refused with one line (every linear frequency is 0 there), and ``modes`` prints a mode
that does not exist at a speed as ``none`` with a note, never a negative frequency.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import contband as cb
from contband.cli import main


def _snapshot(path):
    return {(p.name, p.lstat().st_size, p.lstat().st_mtime_ns) for p in path.iterdir()}


def _one_line_error(err: str) -> str:
    err = err.strip()
    assert "Traceback" not in err, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("contband: error:"), err
    return err


# -- command line: (argv, text the one line must contain) ------------------------------------
CLI_CASES = [
    # models and --set
    (["backbone", "nosuchmodel"], "valid models: duffing, string, band, coupled_duffing"),
    (["backbone", "string", "--set", "velocty=0.5"], "unknown parameter(s) velocty"),
    (["backbone", "string", "--set", "velocity"], "NAME=VALUE"),
    (["backbone", "string", "--set", "=1"], "NAME=VALUE"),
    (["backbone", "string", "--set", "velocity="], "NAME=VALUE"),
    (["backbone", "string", "--set", "velocity=-1"], "0 <= velocity <= 5"),
    (["backbone", "string", "--set", "velocity=7"], "0 <= velocity <= 5"),
    (["backbone", "string", "--set", "velocity=abc"], "velocity must be a number"),
    (["backbone", "string", "--set", "velocity=nan"], "velocity"),
    (["backbone", "string", "--set", "velocity=inf"], "velocity"),
    (["backbone", "string", "--set", "velocity=True"], "velocity must be a number"),
    (["backbone", "string", "--set", "velocity=0.5", "--set", "velocity=0.6"], "given twice"),
    (["backbone", "string", "--set", "n_elements=4.5"], "n_elements must be an integer"),
    (["backbone", "string", "--set", "n_elements=1"], "2 <= n_elements <= 100000"),
    (["backbone", "string", "--set", "n_elements=abc"], "n_elements"),
    (["backbone", "string", "--set", "n_elements=100000"], "needs about"),
    (["backbone", "string", "--set", "strain=linear"], "strain in {green_lagrange, moderate}"),
    (["backbone", "string", "--set", "force_position=0"], "force_position"),
    (["backbone", "string", "--set", "force_position=1"], "force_position"),
    (["backbone", "string", "--set", "force_position=0.01"], "maps to a support node"),
    (["backbone", "string", "--set", "tension=0"], "tension"),
    (["backbone", "string", "--set", "length=-2"], "length"),
    (["backbone", "duffing", "--set", "mass=0"], "0 < mass"),
    (["backbone", "duffing", "--set", "c=-1"], "0 <= c"),
    (["backbone", "band", "--set", "mesh_level=6"], "needs about"),
    (["backbone", "band", "--set", "mesh_level=7"], "mesh_level"),
    (["backbone", "band", "--set", "mesh_level=1.5"], "mesh_level must be an integer"),
    (["backbone", "band", "--set", "formulation=exact"], "formulation in"),
    (["backbone", "band", "--set", "radiation=top"], "radiation in"),
    (["params", "nosuchmodel"], "valid models"),
    # backbone
    (["backbone", "duffing", "--amplitude", "1:0"], "amplitude must increase"),
    (["backbone", "duffing", "--amplitude", "abc"], "START:END"),
    (["backbone", "duffing", "--amplitude", "0:1:2"], "START:END"),
    (["backbone", "duffing", "--amplitude", "-0.01:0.01"], "amplitude must satisfy 0 <= START"),
    (["backbone", "duffing", "--amplitude=-1:-0.5"], "amplitude must satisfy 0 <= START"),
    (["backbone", "duffing", "--amplitude", "0.5:0.5"], "START != END"),
    (["backbone", "duffing", "--amplitude", "0:inf"], "finite"),
    (["backbone", "duffing", "--amplitude", "nan:1"], "finite"),
    (["backbone", "string", "--mode", "0"], "--mode: must be an integer >= 1"),
    (["backbone", "string", "--mode", "-1"], "--mode: must be an integer >= 1"),
    (["backbone", "string", "--mode", "1.5"], "--mode: must be an integer >= 1"),
    (["backbone", "string", "--mode", "abc"], "--mode: must be an integer >= 1"),
    (["backbone", "duffing", "--set", "k=0"], "no oscillating linear mode"),
    (["backbone", "duffing", "--set", "k=-1"], "no oscillating linear mode"),
    (["backbone", "duffing", "--mode", "2"], "mode must be between 1 and 1"),
    (["backbone", "coupled_duffing", "--mode", "3"], "mode must be between 1 and 2"),
    (["backbone", "string", "--mode", "2"], "choose another mode"),
    (["backbone", "duffing", "--harmonics", "x"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--harmonics", "4.5"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--harmonics", "0"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--harmonics", "513"],
     "--harmonics must be 'auto' or an integer >= 1 and <= 512, got 513"),
    (["backbone", "duffing", "--harmonics", "-3"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--h-range", "4.5:8"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "8:4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "0:4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "4:1000"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "-4:8"], "--h-range must be two integers"),
    (["backbone", "duffing", "--max-points", "0"], "--max-points: must be an integer >= 1"),
    (["backbone", "duffing", "--max-points", "-5"], "--max-points: must be an integer >= 1"),
    (["backbone", "duffing", "--max-points", "2.5"], "--max-points: must be an integer >= 1"),
    (["backbone", "duffing", "--max-points", "abc"], "--max-points: must be an integer >= 1"),
    (["backbone", "string", "--max-points", "1"], "max_points must be >= 2"),
    (["backbone", "duffing", "--eps2", "abc"], "--eps2"),
    (["backbone", "duffing", "--eps2", "0"], "eps2"),
    (["backbone", "duffing", "--eps2", "-0.1"], "eps2"),
    (["backbone", "duffing", "--eps2", "nan"], "eps2"),
    (["backbone", "duffing", "--switch-at", "XY"], "--switch-at must be BP<n> or PD<n>"),
    (["backbone", "duffing", "--switch-at", "BP0"], "--switch-at must be BP<n> or PD<n>"),
    (["backbone", "duffing", "--switch-at", "PD1"], "only with --stability"),
    (["backbone", "duffing", "--plot", "plot.txt"], "extension must be one of .png"),
    (["backbone", "duffing", "--plot", "missing/plot.png"], "does not exist"),
    (["backbone", "duffing", "--plot", "."], "is a directory"),
    (["backbone", "duffing", "--plot", "a.png", "--out", "a.png"], "must end in .h5 or .hdf5"),
    (["backbone", "duffing", "--foo"], "unrecognized arguments: --foo"),
    (["backbone", "duffing", "--frequency", "1:2"], "unrecognized arguments"),
    (["backbone", "duffing", "--stability=yes"], "--stability"),
    # response
    (["response", "duffing"], "no excitation"),
    (["response", "string"], "no excitation"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", "-1:1"],
     "--frequency must be positive"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", "0:1"],
     "--frequency must be positive"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", "abc"], "START:END"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", "1:1"], "START != END"),
    (["response", "duffing", "--set", "force=0.1", "--harmonics", "4.5"], "--harmonics"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "force"],
     "--fold-in needs --fold-values"),
    (["response", "duffing", "--set", "force=0.1", "--fold-values", "0.1:0.2"],
     "--fold-values needs --fold-in"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "mass2", "--fold-values",
      "0:1"], "unknown parameter 'mass2'"),
    (["response", "string", "--set", "force=0.5", "--fold-in", "n_elements", "--fold-values",
      "10:20"], "cannot be a continuation parameter"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "force", "--fold-values",
      "0.2:0.3"], "must contain the model's force = 0.1"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "force", "--fold-values",
      "a:b"], "--fold-values must be two numbers"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "force", "--fold-values",
      "0.05:0.2", "--fold-at", "XY"], "--fold-at must be LP<n>"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "force", "--fold-values",
      "0.05:0.2", "--fold-at", "LP0"], "--fold-at must be LP<n>"),
    (["response", "duffing", "--set", "force=0.1", "--mode", "1"], "unrecognized arguments"),
    # sweep
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2"],
     "one of the arguments --amplitude --frequency --free-frequency is required"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "1",
      "--frequency", "1"], "not allowed with argument"),
    (["sweep", "duffing", "--parameter", "mass2", "--values", "1:2", "--amplitude", "1"],
     "unknown parameter 'mass2'"),
    (["sweep", "string", "--parameter", "n_elements", "--values", "10:20", "--amplitude",
      "0.001"], "cannot be a continuation parameter"),
    (["sweep", "string", "--parameter", "strain", "--values", "1:2", "--amplitude", "0.001"],
     "cannot be a continuation parameter"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:1", "--amplitude", "1"],
     "START != END"),
    (["sweep", "duffing", "--parameter", "k", "--values", "abc", "--amplitude", "1"],
     "START:END"),
    (["sweep", "string", "--parameter", "velocity", "--values", "-1:1", "--amplitude",
      "0.001"], "0 <= velocity <= 5"),
    (["sweep", "string", "--parameter", "velocity", "--values", "0:7", "--amplitude",
      "0.001"], "0 <= velocity <= 5"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "0"],
     "--amplitude must be > 0"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "-0.1"],
     "--amplitude must be > 0"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "nan"],
     "--amplitude: must be a finite number"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--frequency", "0"],
     "--frequency must be > 0"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--frequency", "-1"],
     "--frequency must be > 0"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--frequency", "1"],
     "no excitation"),
    (["sweep", "duffing", "--parameter", "k", "--amplitude", "1"],
     "the following arguments are required: --values"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "1",
      "--mode", "0"], "--mode: must be an integer >= 1"),
    # modes
    (["modes", "string", "--n-modes", "0"], "--n-modes: must be an integer >= 1"),
    (["modes", "string", "--n-modes", "-2"], "--n-modes: must be an integer >= 1, got '-2'"),
    (["modes", "string", "--n-modes", "1000000000"],
     "--n-modes must be an integer >= 1 and <= 22 (model 'string' has 22 DOFs)"),
    (["modes", "nosuchmodel"], "valid models"),
    (["modes", "band", "--set", "mesh_lvl=0"], "unknown parameter(s) mesh_lvl"),
    (["modes", "band", "--set", "mesh_level=6"], "needs about"),
    (["modes", "string", "--set", "velocity=-1"], "0 <= velocity <= 5"),
    # reproduce
    (["reproduce", "--quick", "--full"], "not allowed with argument --quick"),
    (["reproduce", "--sections", "linear,nope"], "sections must be among linear"),
    (["reproduce", "--sections", ","], "sections must be among"),
    (["reproduce", "--workers", "0"], "--workers: must be an integer >= 1 and <="),
    # the command itself
    ([], "the following arguments are required: COMMAND"),
    (["nosuchcommand"], "invalid choice: 'nosuchcommand'"),
]

ARCHIVE_CLI_CASES = [
    (["backbone", "duffing", "--out", "missing/bb.h5"], "missing"),
    (["backbone", "duffing", "--out", "."], "."),
    (["backbone", "duffing", "--out", "notes.txt"], "notes.txt"),
    (["backbone", "duffing", "--out", "existing.h5"], "existing.h5"),  # a text file
    (["modes", "duffing", "--out", "missing/modes.h5"], "missing"),
    (["reproduce", "--out", "existing.h5"], "is a file"),
]


@pytest.mark.parametrize("argv, needle", CLI_CASES, ids=[" ".join(a) or "(none)"
                                                           for a, _ in CLI_CASES])
def test_cli_bad_input(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = _one_line_error(captured.err)
    assert needle in err, err
    assert "Traceback" not in captured.out
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("argv, needle", ARCHIVE_CLI_CASES,
                         ids=[" ".join(a) for a, _ in ARCHIVE_CLI_CASES])
def test_cli_bad_archive_path(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing.h5").write_text("my notes, not an archive\n")
    before = _snapshot(tmp_path)
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 5  # refused before the run
    err = _one_line_error(capsys.readouterr().err)
    assert needle in err
    assert _snapshot(tmp_path) == before


def test_cli_force_replaces_a_foreign_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing.h5").write_text("my notes, not an archive\n")
    assert main(["backbone", "duffing", "--quiet", "--out", "existing.h5", "--force"]) == 0
    assert "backbone" in cb.load(tmp_path / "existing.h5")


# -- failures that depend on the result: fail fast, keep what was computed -----------------
@pytest.mark.parametrize("argv, needle", [
    (["backbone", "duffing", "--switch-at", "BP1"], "has 0 point(s) labelled BP"),
    (["response", "duffing", "--set", "force=0.001", "--set", "c=0.5", "--fold-in", "force",
      "--fold-values", "0.0005:0.01"], "the response has 0 fold(s)"),
])
def test_result_dependent_error_still_writes_the_run(argv, needle, tmp_path, capsys):
    out, png = tmp_path / "run.h5", tmp_path / "run.png"
    assert main(argv + ["--quiet", "--out", str(out), "--plot", str(png)]) == 2
    captured = capsys.readouterr()
    assert needle in _one_line_error(captured.err)
    assert "wrote" in captured.out and png.stat().st_size > 1000
    assert len(cb.load(out)) == 1  # the computed branch is kept


# -- Python API --------------------------------------------------------------------------------
def _duffing(**kw):
    return cb.Duffing(**kw)


API_CASES = [
    ("VacuumString velocity=True", lambda: cb.VacuumString(velocity=True), "velocity"),
    ("VacuumString velocity=np.True_", lambda: cb.VacuumString(velocity=np.True_), "velocity"),
    ("VacuumString n_elements=4.5", lambda: cb.VacuumString(n_elements=4.5), "integer"),
    ("VacuumString n_elements=True", lambda: cb.VacuumString(n_elements=True), "n_elements"),
    ("VacuumString velocity=1+2j", lambda: cb.VacuumString(velocity=1 + 2j), "velocity"),
    ("VacuumString velocity=[0.5, 1]", lambda: cb.VacuumString(velocity=[0.5, 1]),
     "velocity"),
    ("VacuumString velocity='fast'", lambda: cb.VacuumString(velocity="fast"), "velocity"),
    ("VacuumString velocity=nan", lambda: cb.VacuumString(velocity=float("nan")), "velocity"),
    ("VacuumString strain=1", lambda: cb.VacuumString(strain=1), "strain"),
    ("VacuumString unknown", lambda: cb.VacuumString(speed=1), "unknown parameter(s) speed"),
    ("VacuumString n_elements=100000", lambda: cb.VacuumString(n_elements=100_000),
     "needs about"),
    ("BandInAir mesh_level=6", lambda: cb.BandInAir(mesh_level=6), "needs about"),
    ("BandInAir mesh_level=2.5", lambda: cb.BandInAir(mesh_level=2.5), "mesh_level"),
    ("Duffing mass=0", lambda: _duffing(mass=0), "mass"),
    ("Duffing c=-1", lambda: _duffing(c=-1), "c"),
    ("Duffing k=True", lambda: _duffing(k=True), "k must be a number"),
    ("with_params bad", lambda: _duffing().with_params(k3="x"), "k3"),
    ("backbone harmonics=4.5", lambda: cb.backbone(_duffing(), (0, 1), harmonics=4.5),
     "harmonics must be an integer"),
    ("backbone harmonics=True", lambda: cb.backbone(_duffing(), (0, 1), harmonics=True),
     "harmonics"),
    ("backbone harmonics=0", lambda: cb.backbone(_duffing(), (0, 1), harmonics=0),
     "harmonics"),
    ("backbone harmonics='7'", lambda: cb.backbone(_duffing(), (0, 1), harmonics="7"),
     "harmonics must be 'auto'"),
    ("backbone h_range=(4.5, 8)", lambda: cb.backbone(_duffing(), (0, 1), h_range=(4.5, 8)),
     "h_range[0] must be an integer"),
    ("backbone h_range=(8, 4)", lambda: cb.backbone(_duffing(), (0, 1), h_range=(8, 4)),
     "h_min <= h_max"),
    ("backbone h_range=4", lambda: cb.backbone(_duffing(), (0, 1), h_range=4), "h_range"),
    ("backbone mode=0", lambda: cb.backbone(_duffing(), (0, 1), mode=0),
     "mode must be an integer >= 1"),
    ("backbone mode=-1", lambda: cb.backbone(_duffing(), (0, 1), mode=-1), "mode"),
    ("backbone mode=1.5", lambda: cb.backbone(_duffing(), (0, 1), mode=1.5), "mode"),
    ("backbone mode=True", lambda: cb.backbone(_duffing(), (0, 1), mode=True), "mode"),
    ("backbone amplitude reversed", lambda: cb.backbone(_duffing(), (1, 0)), "increase"),
    ("backbone amplitude nan", lambda: cb.backbone(_duffing(), (0, float("nan"))),
     "amplitude"),
    ("backbone amplitude string", lambda: cb.backbone(_duffing(), "0:1"), "amplitude"),
    ("backbone amplitude bools", lambda: cb.backbone(_duffing(), (False, True)), "amplitude"),
    ("backbone max_points=0", lambda: cb.backbone(_duffing(), (0, 1), max_points=0),
     "max_points"),
    ("backbone max_points=2.5", lambda: cb.backbone(_duffing(), (0, 1), max_points=2.5),
     "max_points"),
    ("backbone max_points=True", lambda: cb.backbone(_duffing(), (0, 1), max_points=True),
     "max_points"),
    ("backbone eps2=0", lambda: cb.backbone(_duffing(), (0, 1), eps2=0), "eps2"),
    ("backbone eps2=-1", lambda: cb.backbone(_duffing(), (0, 1), eps2=-1), "eps2"),
    ("backbone ref_dof=5", lambda: cb.backbone(_duffing(), (0, 1), ref_dof=5), "ref_dof"),
    ("backbone ref_dof=0.5", lambda: cb.backbone(_duffing(), (0, 1), ref_dof=0.5),
     "ref_dof"),
    ("backbone report_at=[-1]", lambda: cb.backbone(_duffing(), (0, 1), report_at=[-1]),
     "report_at"),
    ("backbone continuer='newton'", lambda: cb.backbone(_duffing(), (0, 1),
                                                         continuer="newton"), "continuer"),
    ("backbone k=0", lambda: cb.backbone(_duffing(k=0), (0, 1)), "no oscillating"),
    ("backbone k=-1", lambda: cb.backbone(_duffing(k=-1), (0, 1)), "no oscillating"),
    ("backbone mode 2 of duffing", lambda: cb.backbone(_duffing(), (0, 1), mode=2),
     "between 1 and 1"),
    ("response no force", lambda: cb.forced_response(_duffing(), (0.5, 2)), "no excitation"),
    ("response frequency (0, 1)", lambda: cb.forced_response(_duffing(force=0.1), (0, 1)),
     "frequency"),
    ("response frequency (-1, 1)", lambda: cb.forced_response(_duffing(force=0.1), (-1, 1)),
     "frequency"),
    ("response frequency (1, 1)", lambda: cb.forced_response(_duffing(force=0.1), (1, 1)),
     "frequency"),
    ("response harmonics=4.5", lambda: cb.forced_response(_duffing(force=0.1), (0.5, 2),
                                                          harmonics=4.5), "harmonics"),
    ("response report_at=['a']", lambda: cb.forced_response(_duffing(force=0.1), (0.5, 2),
                                                            report_at=["a"]), "report_at"),
    ("sweep neither", lambda: cb.parameter_continuation(_duffing(), "k", (1, 2)),
     "exactly one of"),
    ("sweep both", lambda: cb.parameter_continuation(_duffing(), "k", (1, 2), frequency=1,
                                                     amplitude=1), "exactly one of"),
    ("sweep unknown name", lambda: cb.parameter_continuation(_duffing(), "nope", (1, 2),
                                                             amplitude=1), "unknown parameter"),
    ("sweep n_elements", lambda: cb.parameter_continuation(cb.VacuumString(), "n_elements",
                                                           (10, 20), amplitude=1e-3),
     "cannot be a continuation parameter"),
    ("sweep values (1, 1)", lambda: cb.parameter_continuation(_duffing(), "k", (1, 1),
                                                              amplitude=1), "k"),
    ("sweep frequency=0", lambda: cb.parameter_continuation(_duffing(force=0.1), "k", (1, 2),
                                                            frequency=0), "frequency"),
    ("sweep amplitude=-1", lambda: cb.parameter_continuation(_duffing(), "k", (1, 2),
                                                             amplitude=-1), "amplitude"),
    ("sweep mode=0", lambda: cb.parameter_continuation(_duffing(), "k", (1, 2), amplitude=1,
                                                       mode=0), "mode"),
    ("sweep velocity=-1", lambda: cb.parameter_continuation(cb.VacuumString(), "velocity",
                                                            (-1, 1), amplitude=1e-3),
     "0 <= velocity <= 5"),
    ("fold from a backbone", lambda: cb.fold_continuation(
        cb.backbone(_duffing(), (0.01, 0.5)), "force", (0, 1)), "no point LP1"),
    ("HarmonicControl h_min > h_max", lambda: cb.HarmonicControl(8, 8, 4), "harmonics"),
]


@pytest.mark.parametrize("call, needle", [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_api_bad_input(call, needle):
    with pytest.raises(cb.ContbandError) as info:
        call()
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and needle in msg, msg


def _pd_less_branch():
    return cb.forced_response(_duffing(c=0.1, force=0.1), (0.5, 2.5), max_points=10)


def test_api_switching_without_a_special_point():
    from contband.analyses.switching import period_doubled_branch, switch_branch

    br = _pd_less_branch()
    for call, needle in ((lambda: switch_branch(br), "no point labelled 'BP'"),
                         (lambda: period_doubled_branch(br), "no point labelled 'PD'"),
                         (lambda: cb.fold_continuation(br, "force", (0, 1), at="LP9"),
                          "has no point LP9")):
        with pytest.raises(cb.ParameterError, match=needle):
            call()


# -- memory: refused with the estimate and the available memory -------------------------------
def test_memory_refusal_names_estimate_and_available(monkeypatch):
    monkeypatch.setenv("CONTBAND_MEMORY_LIMIT", "1MiB")
    with pytest.raises(cb.ResourceError) as info:
        cb.VacuumString(n_elements=400)  # estimate 23 MiB (measured 21 MiB)
    msg = str(info.value)
    assert "n_elements = 400" in msg and "needs about 23" in msg and "1 MiB available" in msg


def test_memory_of_an_analysis_is_checked_before_it_runs(monkeypatch):
    monkeypatch.setenv("CONTBAND_MEMORY_LIMIT", "5MiB")
    s = cb.VacuumString(n_elements=100)  # the model fits (1.2 MiB)
    t0 = time.perf_counter()
    with pytest.raises(cb.ResourceError, match="an analysis of model 'string'"):
        cb.backbone(s, (0, 0.01))
    assert time.perf_counter() - t0 < 1.0


def test_memory_limit_must_be_a_size(monkeypatch):
    monkeypatch.setenv("CONTBAND_MEMORY_LIMIT", "lots")
    with pytest.raises(cb.ParameterError, match="CONTBAND_MEMORY_LIMIT"):
        cb.VacuumString(n_elements=400)  # small models (< 1 MiB) are not checked


def test_memory_estimates_are_close_to_measured_sizes():
    """The string's dense matrices and the band's fluid count are what the models build."""
    from contband.systems.fluid.band import fluid_size

    for ne in (12, 50, 200):
        s = cb.VacuumString(n_elements=ne)
        built = sum(a.nbytes for a in (s._M, s._C, s._K, s._lap, s._mass1, s._skew1))
        est, _ = s.memory_estimate()
        assert built <= est <= 2.0 * built  # the estimate also counts temporaries
    for kw in ({"mesh_level": 0}, {"mesh_level": 1}, {"n_elements": 24},
               {"slit_edges": "single"}, {"x_margin": 0.0}):
        band = cb.BandInAir(**kw)
        assert fluid_size(band.p) == band.n_fluid  # exact for full-width meshes


@pytest.mark.parametrize("content", [b"plain text\n", b"", b"\x89HDF\r\n\x1a\n\x00\x00"],
                         ids=["text", "empty", "truncated"])
def test_load_of_a_file_that_is_no_archive(tmp_path, content):
    p = tmp_path / "x.h5"
    p.write_bytes(content)
    with pytest.raises(cb.ArchiveError) as info:
        cb.load(p)
    assert len(str(info.value).splitlines()) == 1


def test_load_and_write_paths(tmp_path):
    br = cb.backbone(_duffing(), (0.01, 0.5), max_points=5)
    for call in (lambda: cb.load(tmp_path / "missing.h5"), lambda: cb.load(tmp_path),
                 lambda: cb.write(tmp_path / "missing" / "x.h5", br),
                 lambda: cb.write(tmp_path / "x.h5", []),
                 lambda: cb.write(tmp_path / "x.h5", [br, br])):
        with pytest.raises(cb.ContbandError):
            call()


# -- must show: the critical speed ------------------------------------------------------------
def test_backbone_at_the_critical_speed(capsys):
    # every linear frequency n|1 - V^2| is 0 at V = 1: a one-line refusal (docs/supercritical.md)
    rc = main(["backbone", "string", "--set", "velocity=1", "--quiet", "--max-points", "5"])
    captured = capsys.readouterr()
    if rc == 2:
        _one_line_error(captured.err)
    else:
        first = [ln.split() for ln in captured.out.splitlines() if ln.strip()[:1].isdigit()]
        assert abs(float(first[0][1])) < 1e-3  # F of the first point ~ 0


def test_modes_never_print_a_negative_frequency(capsys):
    rc = main(["modes", "band", "--set", "velocity=1.2", "--set", "mesh_level=0",
               "--n-modes", "2"])
    captured = capsys.readouterr()
    if rc == 2:
        _one_line_error(captured.err)
        return
    rows = [ln.split() for ln in captured.out.splitlines() if ln.strip()[:1].isdigit()]
    assert rows  # a mode that does not exist is 'none' (with a note), never a negative F
    assert all(r[1] == "none" or (float(r[1]) >= 0 and float(r[2]) >= 0) for r in rows)


# -- behaviour that is honoured, not refused ----------------------------------------------------
def test_reversed_frequency_range_is_honoured_and_never_overrun():
    r = cb.forced_response(_duffing(c=0.1, force=0.1), (2.5, 0.5))
    f = r.column("frequency")
    assert r.success and f[0] == pytest.approx(2.5) and f[-1] == pytest.approx(0.5)
    assert f.max() <= 2.5 * (1 + 1e-12) and f.min() >= 0.5 * (1 - 1e-12)


def test_reversed_parameter_range_is_honoured():
    sw = cb.parameter_continuation(_duffing(c=0.1, force=0.1), "force", (0.2, 0.1),
                                   frequency=1.0, harmonics=5)
    assert sw.success and sw.lam[0] == 0.2 and sw.lam[-1] == pytest.approx(0.1)
    assert sw.lam.max() <= 0.2 and sw.lam.min() >= 0.1 * (1 - 1e-12)


@pytest.mark.parametrize("n", [1, 2, 5, 17])
def test_max_points_means_n(n, capsys):
    r = cb.forced_response(_duffing(c=0.1, force=0.1), (0.5, 2.5), max_points=n)
    assert len(r) == n
    if n >= 2:  # the linear limit and the located points count too
        b = cb.backbone(cb.VacuumString(), (0, 0.01), max_points=n)
        assert len(b) == n
    assert main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.1", "--quiet",
                 "--max-points", str(n)]) == 1
    assert f"{n} points" in capsys.readouterr().out


def test_negative_values_are_values_not_options(capsys):
    """``--set k=-1 --frequency 0.2:1`` and ``--values -1:-0.5`` reach the model."""
    rc = main(["sweep", "duffing", "--parameter", "k", "--values", "-0.5:-0.4", "--set",
               "k=-0.5", "--set", "force=0.3", "--set", "c=0.1", "--frequency", "1.2",
               "--quiet", "--max-points", "4"])
    out = capsys.readouterr().out
    assert rc == 1 and "4 points" in out  # a real run (the double-well Duffing)


# -- the real command: Ctrl-C and a closed stdout ---------------------------------------------
def _cli(*args):
    return [sys.executable, "-m", "contband.cli", *args]


ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


@pytest.mark.slow
def test_ctrl_c_inside_a_long_factorization_ends_promptly():
    """``modes band`` at mesh level 2 spends ~20 s in one SuperLU call."""
    proc = subprocess.Popen([sys.executable, "-m", "contband_cli", "modes", "band", "--set",
                             "mesh_level=2"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # imports, mesh (0.3 s), then the factorization
    assert proc.poll() is None
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    waited = time.perf_counter() - t0
    assert proc.returncode == 130
    # (on a loaded machine the imports may still run: the entry point's quiet line)
    assert err.strip() in ("contband: interrupted (SIGINT)", "contband: interrupted")
    assert waited < 4.0  # GRACE = 2 s (measured: 2.1 s; was ~20 s before the watcher)


def test_ctrl_c_during_a_continuation_keeps_the_finished_points(tmp_path):
    out = tmp_path / "bb.h5"
    proc = subprocess.Popen(_cli("backbone", "string", "--set", "n_elements=40", "--amplitude",
                                 "0:0.2", "--h-range", "4:12", "--out", str(out)), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait for a few progress lines, then interrupt
    lines = 0
    while lines < 8:
        line = proc.stderr.readline()
        assert line, "the run ended before it could be interrupted"
        lines += line.strip()[:1].isdigit()
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and last.startswith("contband: interrupted (SIGINT); ")
    assert f"{out} keeps" in last and f"contband resume {out}" in last
    assert "stopped by the user" in stdout and f"wrote {out}" in stdout
    assert len(cb.load(out)["backbone"]) >= 8


def test_a_closed_stdout_ends_quietly():
    r = subprocess.run(["bash", "-c", f"{sys.executable} -m contband.cli params band | head -1"],
                       env=ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.startswith("parameters of model 'band'")
    proc = subprocess.Popen(_cli("backbone", "duffing", "--quiet"), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader goes away before anything is printed
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err == b""


def test_warnings_are_one_line():
    r = subprocess.run(_cli("modes", "string", "--set", "velocity=1.5", "--n-modes", "2"),
                       env=ENV, capture_output=True, text=True, timeout=60)
    assert "Traceback" not in r.stderr
    for line in r.stderr.splitlines():
        assert line.startswith(("contband: warning:", "note:")), r.stderr


# -- issue 18: surface, batch, resume, info, plot, --tol, --threads, execution ----------------
SURF = ["surface", "string", "--velocities", "0.1:0.5:3"]
BAT = ["batch", "duffing", "--parameter", "k3", "--values", "0.5:1"]
NEW_CLI_CASES = [
    # surface: models, velocities, levels, accuracy, execution, limits
    (["surface", "duffing", "--velocities", "0.1:0.5:3"], "a transport velocity"),
    (["surface", "string", "--velocities", ""], "--velocities must not be empty"),
    (["surface", "string", "--velocities", " "], "--velocities must not be empty"),
    (["surface", "string", "--velocities", "0.5:0.1:3"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:0.5:1"], "would compute V0 only"),
    (["surface", "string", "--velocities", "0.1:0.5:0"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:0.5:-2"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:0.5:2.5"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:0.5:100000"], "2 <= N <= 10000"),
    (["surface", "string", "--velocities", "0.1:nan:3"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:inf:3"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1:0.5"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.3,0.2"], "increasing numbers"),
    (["surface", "string", "--velocities", "0.3,0.3"], "increasing numbers"),
    (["surface", "string", "--velocities", "a,b"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1,"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1,7"], "0 <= velocity <= 5"),
    (["surface", "string", "--velocities", "-0.5,0.1"], "0 <= velocity <= 5"),
    (SURF + ["--set", "velocity=0.3"], "--set velocity cannot be used with surface"),
    (SURF + ["--amplitude", "0.01:0"], "amplitude must satisfy 0 <= A0 < A1"),
    (SURF + ["--amplitude", "-0.01:0.01"], "amplitude must satisfy 0 <= A0 < A1"),
    (SURF + ["--amplitude", "0:nan"], "--amplitude must be two finite numbers"),
    (SURF + ["--amplitude", ""], "--amplitude must not be empty"),
    (SURF + ["--amplitudes", "0.02"], "--amplitudes must lie in (0, 0.01]"),
    (SURF + ["--amplitudes", "0"], "--amplitudes must lie in (0, 0.01]"),
    (SURF + ["--amplitudes", "-0.001"], "--amplitudes must lie in (0, 0.01]"),
    (SURF + ["--amplitudes", "x"], "--amplitudes must be numbers separated by commas"),
    (SURF + ["--amplitudes", "0.002,0.002"], "--amplitudes lists a value twice"),
    (SURF + ["--amplitudes", "0.002,nan"], "--amplitudes must be at most 10000 finite"),
    (SURF + ["--amplitudes", ""], "--amplitudes must not be empty"),
    (SURF + ["--frequencies", "nan"], "--frequencies must be at most 10000 finite"),
    (SURF + ["--frequencies", "inf"], "--frequencies must be at most 10000 finite"),
    (SURF + ["--frequencies", "-1"], "frequencies must be > 0"),
    (SURF + ["--frequencies", "0"], "frequencies must be > 0"),
    (SURF + ["--frequencies", "0.5,,0.6"], "--frequencies must be numbers separated by"),
    (SURF + ["--frequencies", ""], "--frequencies must not be empty"),
    (SURF + ["--harmonics", "5", "--h-range", "4:8"], "--h-range applies to --harmonics auto"),
    (SURF + ["--harmonics", "0"], "--harmonics must be 'auto' or an integer"),
    (SURF + ["--harmonics", ""], "--harmonics must not be empty"),
    (SURF + ["--h-range", "8:4"], "--h-range must be two integers"),
    (SURF + ["--tol", "1e-5", "--eps2", "0.1"], "cannot be used together"),
    (SURF + ["--mode", "0"], "--mode: must be an integer >= 1"),
    (SURF + ["--mode", "-1"], "--mode: must be an integer >= 1"),
    (SURF + ["--max-points", "0"], "--max-points: must be an integer >= 1"),
    (SURF + ["--max-points", "10000001"],
     "--max-points: must be an integer >= 1 and <= 10000000, got '10000001'"),
    (["surface", "string", "--velocities", "0:1:10000", "--max-points", "1000000"],
     "needs about"),
    (SURF + ["--plot", "missing/p.png"], "does not exist"),
    (SURF + ["--plot", "."], "is a directory"),
    (SURF + ["--plot", ""], "--plot must not be empty"),
    (SURF + ["--out", "s.txt"], "must end in .h5 or .hdf5"),
    (SURF + ["--out", ""], "--out must not be empty"),
    (SURF + ["--out", "missing/s.h5"], "does not exist"),
    (SURF + ["--workers", "0"], "--workers: must be an integer >= 1 and <="),
    (SURF + ["--workers", "100000"], "--workers: must be an integer >= 1 and <="),
    (SURF + ["--workers", "x"], "--workers: must be an integer >= 1 and <="),
    (SURF + ["--retries", "-1"], "--retries: must be an integer >= 0 and <= 100"),
    (SURF + ["--retries", "1000"], "--retries: must be an integer >= 0 and <= 100"),
    (SURF + ["--executor", "threads"], "invalid choice: 'threads'"),
    (SURF + ["--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --executor dask"),
    (SURF + ["--scheduler", ""], "--scheduler must not be empty"),
    (SURF + ["--dashboard", "127.0.0.1:8787"], "--dashboard applies to --executor dask"),
    (SURF + ["--executor", "dask", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"],
     "--workers cannot be used with --scheduler"),
    (SURF + ["--executor", "dask", "--scheduler", "localhost:8786"],
     "--scheduler must be an address like tcp://HOST:PORT"),
    (SURF + ["--executor", "dask", "--scheduler", "tcp://127.0.0.1:99999"],
     "port in 0..65535"),
    (SURF + ["--threads", "2", "--workers", "8"], "threads on"),
    (SURF + ["--set", "n_elements=1"], "2 <= n_elements <= 100000"),
    # batch
    (["batch", "duffing", "--parameter", "nosuch", "--values", "1:2"], "unknown parameter"),
    (["batch", "duffing", "--parameter", "", "--values", "1:2"], "--parameter must not be"),
    (["batch", "duffing", "--parameter", "k3", "--values", "1:1"], "START != END"),
    (["batch", "duffing", "--parameter", "k3", "--values", ""], "--values must not be empty"),
    (["batch", "duffing", "--parameter", "k3", "--values", "1:x"], "two numbers START:END"),
    (["batch", "duffing", "--parameter", "k3", "--values", "1:inf"], "finite"),
    (["batch", "duffing", "--parameter", "k3"], "the following arguments are required"),
    (BAT + ["--count", "1"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--count", "0"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--count", "-3"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--count", "2.5"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--count", "100000"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--count", "x"], "--count: must be an integer >= 2 and <= 10000"),
    (BAT + ["--analysis", "fold"], "invalid choice: 'fold'"),
    (BAT + ["--frequency", "1:2"], "--frequency cannot be used with --analysis backbone"),
    (BAT + ["--analysis", "response", "--amplitude", "0:1"],
     "--amplitude cannot be used with --analysis response"),
    (BAT + ["--analysis", "response"], "no excitation at k3 = 0.5"),
    (["batch", "duffing", "--parameter", "force", "--values", "0:1", "--analysis",
      "response"], "no excitation at force = 0"),
    (BAT + ["--analysis", "response", "--set", "force=0.1", "--frequency", "0:1"],
     "--frequency must be positive"),
    (["batch", "string", "--parameter", "strain", "--values", "0:1"], "not a range"),
    (["batch", "string", "--parameter", "n_elements", "--values", "10:20", "--count", "4"],
     "non-integer values"),
    (["batch", "string", "--parameter", "velocity", "--values", "0:7"],
     "0 <= velocity <= 5"),
    (BAT + ["--amplitude", "1:0"], "--amplitude must satisfy 0 <= A0 < A1"),
    (BAT + ["--amplitude", "-1:1"], "--amplitude must satisfy 0 <= A0 < A1"),
    (BAT + ["--amplitude", "0:nan"], "finite"),
    (BAT + ["--harmonics", "0"], "--harmonics must be 'auto' or an integer"),
    (BAT + ["--max-points", "0"], "--max-points: must be an integer >= 1"),
    (BAT + ["--max-points", "x"], "--max-points: must be an integer >= 1"),
    (BAT + ["--plot", "p.txt"], "extension must be one of .png"),
    (BAT + ["--plot", "missing/p.png"], "does not exist"),
    (BAT + ["--out", "missing/b.h5"], "does not exist"),
    (BAT + ["--out", "b.txt"], "must end in .h5 or .hdf5"),
    (BAT + ["--out", "."], "must end in .h5"),
    (BAT + ["--out", "b.h5", "--force", "--count", "3", "--plot", "."], "is a directory"),
    (BAT + ["--workers", "0"], "--workers: must be an integer >= 1 and <="),
    (BAT + ["--retries", "-2"], "--retries: must be an integer >= 0 and <= 100"),
    (BAT + ["--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --executor dask"),
    (BAT + ["--set", "k3=nan"], "k3"),
    (BAT + ["--tol", "1e-5", "--eps2", "0.1"], "cannot be used together"),
    # --tol and --threads, on every computing command
    (["backbone", "duffing", "--tol", "0"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "1"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "-1e-4"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "1e-20"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "nan"], "--tol: must be a finite number"),
    (["backbone", "duffing", "--tol", "inf"], "--tol: must be a finite number"),
    (["backbone", "duffing", "--tol", "x"], "--tol: must be a number"),
    (["backbone", "duffing", "--tol", ""], "--tol: must be a number"),
    (["backbone", "duffing", "--tol", "1e-5", "--eps2", "0.1"], "cannot be used together"),
    (["backbone", "duffing", "--eps2", "2"], "--eps2: must be a relative tolerance"),
    (["response", "duffing", "--set", "force=0.1", "--tol", "5"],
     "--tol: must be a relative tolerance"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "1",
      "--tol", "0"], "--tol: must be a relative tolerance"),
    (BAT + ["--tol", "0"], "--tol: must be a relative tolerance"),
    (SURF + ["--tol", "1e300"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--threads", "0"], "--threads: must be an integer >= 1 and <="),
    (["backbone", "duffing", "--threads", "-1"], "--threads: must be an integer >= 1 and <="),
    (["backbone", "duffing", "--threads", "1.5"], "--threads: must be an integer >= 1 and <="),
    (["backbone", "duffing", "--threads", "x"], "--threads: must be an integer >= 1 and <="),
    (["backbone", "duffing", "--threads", ""], "--threads: must be an integer >= 1 and <="),
    (["backbone", "duffing", "--threads", "100000"], "--threads: must be an integer >= 1 and <="),
    (["response", "duffing", "--set", "force=0.1", "--threads", "0"], "--threads"),
    (["sweep", "duffing", "--parameter", "k", "--values", "1:2", "--amplitude", "1",
      "--threads", "9999"], "--threads"),
    (SURF + ["--threads", "0"], "--threads: must be an integer >= 1 and <="),
    (BAT + ["--threads", "0"], "--threads: must be an integer >= 1 and <="),
    # combinations the trace commands cannot use
    (["backbone", "duffing", "--harmonics", "5", "--h-range", "4:8"],
     "--h-range applies to --harmonics auto"),
    (["backbone", "string", "--set", "velocity=1.5", "--start", "rotating-wave",
      "--stability"], "--stability cannot be used with --start rotating-wave"),
    (["backbone", "string", "--set", "velocity=1.5", "--start", "air-density",
      "--switch-at", "BP1"], "--switch-at cannot be used with --start air-density"),
    (["backbone", "string", "--start", "sideways"], "invalid choice: 'sideways'"),
    (["response", "duffing", "--set", "force=0.1", "--fold-at", "LP2"],
     "--fold-at needs --fold-in"),
    (["sweep", "duffing", "--set", "force=0.1", "--parameter", "k", "--values", "1:2",
      "--frequency", "1", "--mode", "1"], "--mode cannot be used with --frequency"),
    (["backbone", "duffing", "--max-points", "10000001"],
     "--max-points: must be an integer >= 1 and <= 10000000, got '10000001'"),
    (["backbone", "string", "--set", "n_elements=400", "--max-points", "1000000"],
     "needs about"),
    (["backbone", "duffing", "--out", ""], "--out must not be empty"),
    (["backbone", "duffing", "--plot", ""], "--plot must not be empty"),
    (["backbone", "duffing", "--amplitude", ""], "--amplitude must not be empty"),
    (["backbone", "duffing", "--harmonics", ""], "--harmonics must not be empty"),
    (["backbone", "duffing", "--set", ""], "--set must not be empty"),
    (["backbone", "duffing", "--switch-at", ""], "--switch-at must not be empty"),
    (["backbone", ""], "model must not be empty"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", ""],
     "--frequency must not be empty"),
    (["response", "duffing", "--set", "force=0.1", "--fold-in", "", "--fold-values", "0:1"],
     "--fold-in must not be empty"),
    (["sweep", "duffing", "--parameter", "", "--values", "1:2", "--amplitude", "1"],
     "--parameter must not be empty"),
    (["modes", "duffing", "--out", ""], "--out must not be empty"),
    (["params", ""], "model must not be empty"),
    (["reproduce", "--out", ""], "--out must not be empty"),
    (["reproduce", "--sections", ""], "--sections must not be empty"),
    (["reproduce", "--retries", "-1"], "--retries: must be an integer >= 0 and <= 100"),
    (["reproduce", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --executor dask"),
]


@pytest.mark.parametrize("argv, needle", NEW_CLI_CASES,
                         ids=[" ".join(a) or "(none)" for a, _ in NEW_CLI_CASES])
def test_cli_bad_input_surface_batch_and_options(argv, needle, tmp_path, monkeypatch,
                                                 capsys):
    test_cli_bad_input(argv, needle, tmp_path, monkeypatch, capsys)


@pytest.fixture(scope="module")
def archive_files(tmp_path_factory):
    """A folder with an archive and the files that are no archive, for info/plot/resume."""
    d = tmp_path_factory.mktemp("files")
    cb.write(d / "good.h5", cb.backbone(_duffing(), (0.01, 0.5), max_points=5))
    data = (d / "good.h5").read_bytes()
    (d / "trunc.h5").write_bytes(data[: len(data) // 2])
    (d / "notes.txt").write_text("my notes\n")
    (d / "notes.h5").write_text("my notes\n")
    (d / "empty.h5").write_bytes(b"")
    (d / "dir.h5").mkdir()
    (d / "loop.h5").symlink_to("loop.h5")
    (d / "dangling.h5").symlink_to("nowhere.h5")
    return d


FILE_CASES = [
    (["info", "missing.h5"], "no such file"),
    (["info", "dir.h5"], "is a directory"),
    (["info", "."], "is a directory"),
    (["info", ""], "file must not be empty"),
    (["info", "notes.txt"], "not an HDF5 file"),
    (["info", "notes.h5"], "not an HDF5 file"),
    (["info", "empty.h5"], "is empty"),
    (["info", "trunc.h5"], "truncated or damaged"),
    (["info", "loop.h5"], "symbolic link that cannot be followed"),
    (["info", "dangling.h5"], "the link points to"),
    (["info"], "the following arguments are required: file"),
    (["plot", "missing.h5"], "no such file"),
    (["plot", "trunc.h5"], "truncated or damaged"),
    (["plot", "empty.h5"], "is empty"),
    (["plot", "good.h5", "--out", "p.pdf"], "--out must end in .png"),
    (["plot", "good.h5", "--out", ""], "--out must not be empty"),
    (["plot", "good.h5", "--out", "missing/p.png"], "does not exist"),
    (["plot", "good.h5", "--out", "dir.h5"], "must end in .png"),
    (["plot", "good.h5", "--x", "nosuch"], "has the column 'nosuch'"),
    (["plot", "good.h5", "--y", ""], "--y must not be empty"),
    (["resume", "missing.h5"], "no such file"),
    (["resume", "dir.h5"], "is a directory"),
    (["resume", ""], "file must not be empty"),
    (["resume", "notes.h5"], "not an HDF5 file"),
    (["resume", "trunc.h5"], "truncated or damaged"),
    (["resume", "loop.h5"], "symbolic link that cannot be followed"),
    (["resume", "good.h5", "--workers", "0"], "--workers: must be an integer >= 1 and <="),
    (["resume", "good.h5", "--retries", "-1"], "--retries: must be an integer >= 0 and <= 100"),
    (["resume", "good.h5", "--scheduler", "tcp://127.0.0.1:1"],
     "--scheduler needs --executor dask"),
    (["resume", "good.h5", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1",
      "--workers", "2"], "--workers cannot be used with --scheduler"),
    (["resume", "good.h5", "--threads", "0"], "unrecognized arguments: --threads"),
    (["backbone", "duffing", "--out", "notes.h5"], "exists and is not a contband archive"),
    (["backbone", "duffing", "--out", "loop.h5"], "symbolic link that cannot be followed"),
    (["backbone", "duffing", "--out", "dir.h5"], "is a directory"),
]


@pytest.mark.parametrize("argv, needle", FILE_CASES, ids=[" ".join(a) for a, _ in FILE_CASES])
def test_cli_bad_files(argv, needle, archive_files, monkeypatch, capsys):
    monkeypatch.chdir(archive_files)
    before = _snapshot(archive_files)
    assert main(argv) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert needle in err, err
    assert _snapshot(archive_files) == before


def test_resume_of_a_complete_archive_changes_nothing(archive_files, monkeypatch, capsys):
    monkeypatch.chdir(archive_files)
    before = _snapshot(archive_files)
    assert main(["resume", "good.h5"]) == 0
    assert "nothing to resume" in capsys.readouterr().out
    assert _snapshot(archive_files) == before


# -- the Python API: every public function checks its arguments ------------------------------
def _br():
    return cb.backbone(_duffing(), (0.01, 0.5), max_points=5)


def _fr():
    return cb.forced_response(_duffing(c=0.1, force=0.1), (0.5, 2.0), max_points=5)


def _string():
    return cb.VacuumString(n_elements=8)


NEW_API_CASES = [
    ("backbone system='x'", lambda: cb.backbone("x", (0, 1)), "system must be a contband"),
    ("backbone system=None", lambda: cb.backbone(None, (0, 1)), "system must be a contband"),
    ("backbone system=class", lambda: cb.backbone(cb.Duffing, (0, 1)), "system must be"),
    ("backbone progress=1", lambda: cb.backbone(_duffing(), (0, 1), progress=1),
     "progress must be a function"),
    ("backbone stability='yes'", lambda: cb.backbone(_duffing(), (0, 1), stability="yes"),
     "stability must be True or False"),
    ("backbone stability=1", lambda: cb.backbone(_duffing(), (0, 1), stability=1),
     "stability must be True or False"),
    ("backbone sink=object()", lambda: cb.backbone(_duffing(), (0, 1), sink=object()),
     "sink must be an archive writer"),
    ("backbone tol=2", lambda: cb.backbone(_duffing(), (0, 1), tol=2),
     "tol must be a relative tolerance >= 1e-13 and <= 0.5, got 2"),
    ("backbone tol=0", lambda: cb.backbone(_duffing(), (0, 1), tol=0), "tol must be"),
    ("backbone tol='x'", lambda: cb.backbone(_duffing(), (0, 1), tol="x"), "tol must be"),
    ("backbone tol=nan", lambda: cb.backbone(_duffing(), (0, 1), tol=float("nan")), "tol"),
    ("backbone tol and eps2", lambda: cb.backbone(_duffing(), (0, 1), tol=1e-4, eps2=0.1),
     "not both"),
    ("backbone eps2=1", lambda: cb.backbone(_duffing(), (0, 1), eps2=1),
     "eps2 must be a relative tolerance >= 1e-13 and <= 0.5, got 1"),
    ("backbone name=''", lambda: cb.backbone(_duffing(), (0, 1), name=""),
     "name must be a non-empty string"),
    ("backbone name=3", lambda: cb.backbone(_duffing(), (0, 1), name=3), "name must be"),
    ("backbone newton='x'", lambda: cb.backbone(_duffing(), (0, 1), newton="x"),
     "newton must be a NewtonOptions"),
    ("backbone step=5", lambda: cb.backbone(_duffing(), (0, 1), step=5),
     "step must be a StepOptions"),
    ("backbone continuer=[]", lambda: cb.backbone(_duffing(), (0, 1), continuer=[]),
     "continuer must be one of"),
    ("backbone harmonics=10**6", lambda: cb.backbone(_duffing(), (0, 1), harmonics=10**6),
     "harmonics must be an integer >= 1 and <= 512"),
    ("backbone harmonics=1e300", lambda: cb.backbone(_duffing(), (0, 1), harmonics=1e300),
     "harmonics must be an integer"),
    ("backbone h_range=(1, 1e9)", lambda: cb.backbone(_duffing(), (0, 1), h_range=(1, 10**9)),
     "h_range[1] must be an integer >= 1 and <= 512"),
    ("backbone max_points=1e9", lambda: cb.backbone(_duffing(), (0, 1), max_points=10**9),
     "max_points must be an integer >= 1 and <= 10000000"),
    ("backbone report_at_frequency=5", lambda: cb.backbone(_duffing(), (0, 1),
                                                            report_at_frequency=5),
     "report_at_frequency must be a sequence"),
    ("backbone report_at_frequency=[nan]", lambda: cb.backbone(
        _duffing(), (0, 1), report_at_frequency=[float("nan")]), "report_at_frequency[0]"),
    ("backbone report_at=np.ones((2,2))", lambda: cb.backbone(
        _duffing(), (0, 1), report_at=np.ones((2, 2))), "report_at must be a flat sequence"),
    ("backbone amplitude=np.ones((2,2))", lambda: cb.backbone(_duffing(), np.ones((2, 2))),
     "amplitude must be a pair"),
    ("backbone start='sideways'", lambda: cb.backbone(_duffing(), (0, 1), start="sideways"),
     "start must be one of"),
    ("backbone start=rotating_wave stability", lambda: cb.backbone(
        cb.VacuumString(velocity=1.5, n_elements=8), (0.002, 0.006), start="rotating_wave",
        stability=True), "stability cannot be used with start='rotating_wave'"),
    ("backbone start=air_density ref_dof", lambda: cb.backbone(
        cb.VacuumString(velocity=1.5, n_elements=8), (0.002, 0.006), start="air_density",
        ref_dof=3), "ref_dof cannot be used with start='air_density'"),
    ("response system=None", lambda: cb.forced_response(None, (0.5, 2)), "system must be"),
    ("response amplitude_maximum='no'", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), amplitude_maximum="no"),
     "amplitude_maximum must be True or False"),
    ("response report_amplitude=[-1]", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), report_amplitude=[-1]), "report_amplitude[0]"),
    ("response frequency=np.ones((2,2))", lambda: cb.forced_response(
        _duffing(force=0.1), np.ones((2, 2))), "frequency must be a pair"),
    ("sweep name=5", lambda: cb.parameter_continuation(_duffing(), 5, (1, 2), amplitude=1),
     "name must be a non-empty string"),
    ("sweep free with amplitude", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), amplitude=0.1, free=True), "free=True needs frequency="),
    ("sweep free='yes'", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), frequency=1.0, free="yes"), "free must be True or False"),
    ("sweep amplitude_max with amplitude", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), amplitude=0.1, amplitude_max=0.5),
     "amplitude_max applies to free=True"),
    ("sweep amplitude_max='x'", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), frequency=1.0, free=True, amplitude_max="x"),
     "amplitude_max must be a finite number"),
    ("sweep report_at='x'", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), amplitude=1, report_at="x"), "report_at must be a sequence"),
    ("sweep stability=None", lambda: cb.parameter_continuation(
        _duffing(), "k", (1, 2), amplitude=1, stability=None), "stability must be True"),
    ("fold start='x'", lambda: cb.fold_continuation("x", "force", (0, 1)),
     "start must be a Branch"),
    ("fold at=True", lambda: cb.fold_continuation(_fr(), "force", (0, 1), at=True),
     "at must be a label"),
    ("fold direction=0", lambda: cb.fold_continuation(_fr(), "force", (0, 1), direction=0),
     "no point LP1"),
    ("fold bothside='x'", lambda: cb.fold_continuation(_fr(), "force", (0, 1), bothside="x"),
     "bothside must be True or False"),
    ("fold parameter=3", lambda: cb.fold_continuation(_fr(), 3, (0, 1)), "parameter must be"),
    ("fold harmonics=0", lambda: cb.fold_continuation(_fr(), "force", (0, 1), harmonics=0),
     "harmonics must be an integer"),
    ("fold progress='x'", lambda: cb.fold_continuation(_fr(), "force", (0, 1), progress="x"),
     "progress must be a function"),
    ("surface of duffing", lambda: cb.surface(_duffing(), [0.1]), "a transport velocity"),
    ("surface system='x'", lambda: cb.surface("x", [0.1]), "system must be a contband"),
    ("surface velocities=[]", lambda: cb.surface(_string(), []), "at least one value"),
    ("surface velocities=0.3", lambda: cb.surface(_string(), 0.3),
     "velocities must be a sequence"),
    ("surface velocities decreasing", lambda: cb.surface(_string(), [0.2, 0.1]),
     "increase strictly"),
    ("surface velocities=[nan]", lambda: cb.surface(_string(), [float("nan")]),
     "velocities[0]"),
    ("surface velocity=7", lambda: cb.surface(_string(), [7.0]), "0 <= velocity <= 5"),
    ("surface unknown kwarg", lambda: cb.surface(_string(), [0.1], foo=1),
     "unknown backbone argument(s) foo"),
    ("surface tol='x'", lambda: cb.surface(_string(), [0.1], tol="x"), "tol must be"),
    ("surface amplitude='0:1'", lambda: cb.surface(_string(), [0.1], amplitude="0:1"),
     "amplitude must be a pair"),
    ("surface amplitudes=[2]", lambda: cb.surface(_string(), [0.1], amplitudes=[2]),
     "amplitudes must lie in"),
    ("surface frequencies='x'", lambda: cb.surface(_string(), [0.1], frequencies="x"),
     "frequencies must be a sequence"),
    ("surface runner=5", lambda: cb.surface(_string(), [0.1], runner=5), "runner must be"),
    ("surface workers=0", lambda: cb.surface(_string(), [0.1], workers=0), "workers must be"),
    ("surface start=rotating_wave", lambda: cb.surface(_string(), [0.1],
                                                        start="rotating_wave"),
     "start='linear'"),
    ("write ['not a branch']", lambda: cb.write("w.h5", ["not a branch"]),
     "branches[0] must be a contband Branch"),
    ("write 'x'", lambda: cb.write("w.h5", "x"), "branches must be a Branch"),
    ("write path=123", lambda: cb.write(123, _br()), "path must be a file name"),
    ("write path=''", lambda: cb.write("", _br()), "path must not be empty"),
    ("write path=None", lambda: cb.write(None, _br()), "path must be a file name"),
    ("write mode='x'", lambda: cb.write("w.h5", _br(), mode="x"), "mode must be 'w' or 'a'"),
    ("write force='yes'", lambda: cb.write("w.h5", _br(), force="yes"),
     "force must be True or False"),
    ("write command='contband x'", lambda: cb.write("w.h5", _br(), command="contband x"),
     "command must be a list of strings"),
    ("write coefficients=[[nan]]", lambda: cb.write("w.h5", _br(), coefficients=[[None] * 4
                                                                         + [[[np.nan]]]]),
     "coefficients[0][4] must be a finite"),
    ("write coefficients short", lambda: cb.write("w.h5", _br(), coefficients=[[None]]),
     "coefficients[0] must hold one array"),
    ("write loaded tables", lambda: cb.write("w2.h5", list(cb.load("w.h5").values())),
     "read from an archive"),
    ("load path=123", lambda: cb.load(123), "path must be a file name"),
    ("load path=''", lambda: cb.load(""), "must not be empty"),
    ("amplitude of 'x'", lambda: cb.amplitude("x"), "branch must be a contband Branch"),
    ("amplitude output=99", lambda: cb.amplitude(_br(), output=99), "output DOF"),
    ("amplitude output='x'", lambda: cb.amplitude(_br(), output="x"), "output"),
    ("amplitude output=[nan]", lambda: cb.amplitude(_br(), output=[float("nan")]),
     "output weights must be finite"),
    ("time_history of a branch", lambda: cb.time_history(_br()),
     "point must be a contband Point"),
    ("time_history n_samples=1", lambda: cb.time_history(_br().points[-1], n_samples=1),
     "n_samples must be an integer"),
    ("time_history n_samples=1e12", lambda: cb.time_history(_br().points[-1],
                                                            n_samples=10**12), "n_samples"),
    ("time_history periods=0", lambda: cb.time_history(_br().points[-1], periods=0),
     "periods must be a finite number > 0"),
    ("time_history periods='x'", lambda: cb.time_history(_br().points[-1], periods="x"),
     "periods"),
    ("deflection_at index=2.5", lambda: cb.deflection_at(cb.backbone(
        _string(), (0, 0.005), max_points=3), 2.5), "index must be an integer"),
    ("deflection_at branch=5", lambda: cb.deflection_at(5, 0), "branch must be"),
    ("deflection_at n_t=10**9", lambda: cb.deflection_at(cb.backbone(
        _string(), (0, 0.005), max_points=3), 1, n_t=10**9), "n_t must be an integer"),
    ("linear_modes system='x'", lambda: cb.linear_modes("x"), "system must be"),
    ("linear_modes n_modes=0", lambda: cb.linear_modes(_duffing(), n_modes=0),
     "n_modes must be an integer"),
    ("linear_modes rtol=-1", lambda: cb.linear_modes(_duffing(), rtol=-1), "rtol"),
    ("rotating_wave system=None", lambda: cb.rotating_wave(None, 0.005), "system must be"),
    ("rotating_wave amplitude='x'", lambda: cb.rotating_wave(
        cb.VacuumString(velocity=1.5, n_elements=8), "x"), "amplitude must be"),
    ("HarmonicControl h_start='x'", lambda: cb.HarmonicControl(h_start="x"),
     "h_start must be an integer"),
    ("HarmonicControl tol='x'", lambda: cb.HarmonicControl(tol="x"), "tol must be"),
    ("HarmonicControl criterion='abc'", lambda: cb.HarmonicControl(criterion="abc"),
     "criterion must be one of"),
    ("HarmonicControl patience=-1", lambda: cb.HarmonicControl(patience=-1), "patience"),
    ("HarmonicControl low=[]", lambda: cb.HarmonicControl(low=[]), "low must be"),
    ("NewtonOptions tol='x'", lambda: cb.NewtonOptions(tol="x"), "newton tol must be"),
    ("NewtonOptions max_iter=0", lambda: cb.NewtonOptions(max_iter=0), "newton max_iter"),
    ("NewtonOptions max_iter=2.5", lambda: cb.NewtonOptions(max_iter=2.5), "newton max_iter"),
    ("StepOptions ds='x'", lambda: cb.StepOptions(ds="x"), "ds must be a finite number"),
    ("StepOptions ds=-1", lambda: cb.StepOptions(ds=-1), "ds must be > 0"),
    ("StepOptions ds=inf", lambda: cb.StepOptions(ds=float("inf")), "ds must be"),
    ("StepOptions max_points=0", lambda: cb.StepOptions(max_points=0), "max_points"),
    ("StepOptions ds_min > ds_max", lambda: cb.StepOptions(ds_min=1, ds_max=0.1),
     "0 < ds_min <= ds <= ds_max"),
    ("StepOptions growth=1+2j", lambda: cb.StepOptions(growth=1 + 2j), "growth must be"),
    ("HarmonicBalance system='x'", lambda: cb.HarmonicBalance("x", 4), "system must be"),
    ("HarmonicBalance n_harmonics=0", lambda: cb.HarmonicBalance(_duffing(), 0),
     "n_harmonics must be an integer"),
    ("HarmonicBalance n_harmonics=10**9", lambda: cb.HarmonicBalance(_duffing(), 10**9),
     "n_harmonics must be an integer >= 1 and <= 640"),
    ("HarmonicBalance n_time='x'", lambda: cb.HarmonicBalance(_duffing(), 4, n_time="x"),
     "n_time must be an integer"),
    ("HarmonicBalance n_time=3", lambda: cb.HarmonicBalance(_duffing(), 4, n_time=3),
     "n_time must be an integer >="),
    ("HarmonicBalance sparse=np.ones(2)", lambda: cb.HarmonicBalance(
        _duffing(), 4, sparse=np.ones(2)), "sparse must be True or False"),
    ("PseudoArclength step=5", lambda: cb.PseudoArclength(step=5), "step must be a Step"),
    ("PseudoArclength events=5", lambda: cb.PseudoArclength(events=5), "events must be"),
    ("NaturalParameter events=['x']", lambda: cb.NaturalParameter(events=["x"]),
     "events[0] must be a Event"),
    ("PseudoArclength locate_tol=0", lambda: cb.PseudoArclength(locate_tol=0),
     "locate_tol must be"),
    ("set_threads(0)", lambda: cb.set_threads(0), "threads must be an integer >= 1 and <= 4096"),
    ("set_threads('x')", lambda: cb.set_threads("x"), "threads must be an integer"),
    ("set_threads(nan)", lambda: cb.set_threads(float("nan")), "threads must be"),
    ("limit_threads(-1)", lambda: cb.limit_threads(-1).__enter__(), "threads must be"),
    ("defaults('nope')", lambda: cb.defaults("nope"), "unknown analysis 'nope'"),
    ("defaults(5)", lambda: cb.defaults(5), "unknown analysis 5"),
    ("Duffing mass=np.ones(2)", lambda: cb.Duffing(mass=np.ones(2)), "mass"),
    ("CoupledDuffing k=None", lambda: cb.CoupledDuffing(k=None), "k must be a number"),
    ("KirchhoffString velocity='fast'", lambda: cb.KirchhoffString(velocity="fast"),
     "velocity"),
    ("BandInAir mesh_level=-1", lambda: cb.BandInAir(mesh_level=-1), "mesh_level"),
    ("run_tasks of numbers", lambda: __import__("contband.execution").execution.run_tasks(
        [1, 2]), "run_tasks expects Task objects"),
    ("run_tasks workers=0", lambda: __import__("contband.execution").execution.run_tasks(
        [], workers=0), "workers must be an integer"),
    ("Task of a string", lambda: __import__("contband.execution").execution.Task("x"),
     "Task function must be callable"),
]


@pytest.fixture(scope="module")
def api_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("api")
    cb.write(d / "w.h5", _br())
    return d


@pytest.mark.parametrize("call, needle", [c[1:] for c in NEW_API_CASES],
                         ids=[c[0] for c in NEW_API_CASES])
def test_api_bad_input_everywhere(call, needle, api_dir, monkeypatch):
    monkeypatch.chdir(api_dir)
    before = _snapshot(api_dir)
    with pytest.raises(cb.ContbandError) as info:
        call()
    assert _snapshot(api_dir) == before  # refused before anything was written
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and needle in msg, msg


# -- a user's model: NaN/inf, wrong shapes and exceptions are named --------------------------
class _UserModel(cb.System):
    """A Duffing oscillator written by a user, with one of its methods made faulty."""

    name = "user"
    parameters = (cb.Parameter("fault", 0.0, doc="which fault", lower=0, upper=6),)

    @property
    def n_dof(self):
        return 1

    def mass(self):
        return np.eye(2) if self.p["fault"] == 5 else np.eye(1)

    def damping(self):
        return np.zeros((1, 1))

    def stiffness(self):
        return np.array([[np.inf]]) if self.p["fault"] == 6 else np.eye(1)

    def nonlinear_force(self, q, qd):
        f, big = q**3, np.max(np.abs(q)) > 0.3
        if self.p["fault"] == 1 and big:
            return f * np.nan
        if self.p["fault"] == 2 and big:
            raise ZeroDivisionError("my model divided by zero")
        if self.p["fault"] == 3:
            return f[:, :0]
        return f

    def nonlinear_tangent(self, q, qd):
        if self.p["fault"] == 4:
            return np.zeros((q.shape[0], 3)), None
        return 3 * q**2, None


@pytest.mark.parametrize("fault, needle", [
    (1, "_UserModel.nonlinear_force returned NaN at"),
    (2, "_UserModel.nonlinear_force raised ZeroDivisionError: my model divided by zero"),
])
def test_a_models_nan_or_exception_keeps_the_branch_and_says_where(fault, needle):
    br = cb.backbone(_UserModel(fault=fault), (0.01, 1.0))
    assert br.status is cb.Status.MODEL_ERROR and len(br) > 3  # the points before it kept
    assert needle in br.message and f"computing point {len(br)}" in br.message
    assert "amplitude = " in br.message and "\n" not in br.message


@pytest.mark.parametrize("fault, needle", [
    (3, "_UserModel.nonlinear_force returned shape (21, 0); expected (21, 1)"),
    (4, "_UserModel.nonlinear_tangent (dfdq) returned shape (21, 3); expected (21, 1)"),
    (5, "_UserModel.mass returned shape (2, 2); expected (1, 1)"),
    (6, "_UserModel.stiffness has NaN or inf entries"),
])
def test_a_models_wrong_shape_is_refused_at_once(fault, needle):
    t0 = time.perf_counter()
    with pytest.raises(cb.ModelError) as info:
        cb.backbone(_UserModel(fault=fault), (0.01, 1.0))
    assert needle in str(info.value) and time.perf_counter() - t0 < 2.0


def test_a_models_failure_in_the_cli_is_one_line_and_kept(tmp_path, monkeypatch, capsys):
    import contband.cli._common as common

    monkeypatch.setitem(common.MODELS, "user", (_UserModel, {"amplitude": "0.01:1",
                                                            "frequency": "0.5:2"}))
    out = tmp_path / "u.h5"
    assert main(["backbone", "user", "--set", "fault=1", "--quiet", "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "returned NaN" in captured.out and "Traceback" not in captured.err
    assert cb.load(out)["backbone"].status == "MODEL_ERROR"
    assert main(["backbone", "user", "--set", "fault=4", "--quiet"]) == 2
    assert "nonlinear_tangent (dfdq) returned shape" in _one_line_error(capsys.readouterr().err)


# -- a third corpus (issue 18, item 6): general malformed values on every command -------------
#: Malformed numbers (unicode minus, hex, underscores, overflow to inf, separators of another
#: syntax), counts in float syntax, option values of the wrong arity, paths that are
#: neither file nor directory, and options a command does not have.
S6 = ["surface", "string", "--set", "n_elements=6", "--velocities", "0.1:0.5:3",
      "--harmonics", "4"]
B6 = ["batch", "duffing", "--parameter", "k3", "--values", "0.5:1", "--count", "3"]
LONG = "x" * 300 + ".h5"  # beyond the 255 bytes of a file name
CORPUS_CLI = [
    (["surface", "string", "--velocities", "0.1:0.5:3:4"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "1e400:2:3"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "\u22120.1:0.5:3"], "--velocities must be V0:V1:N"),
    (["surface", "string", "--velocities", "0.1;0.5;3"], "--velocities must be V0:V1:N"),
    (S6 + ["--amplitude", "0:0.01:3"], "--amplitude must be START:END"),
    (S6 + ["--amplitude", "0:1e400"], "--amplitude must be two finite numbers"),
    (S6 + ["--amplitude", "0.005"], "--amplitude must be START:END"),
    (S6 + ["--frequencies", "0.5,0.5"], "--frequencies lists a value twice"),
    (S6[:-2] + ["--h-range", "4:600"], "1 <= HMIN <= HMAX <= 512"),
    (S6[:-2] + ["--h-range", "0:8"], "1 <= HMIN <= HMAX <= 512"),
    (S6[:-2] + ["--h-range", "4.5:8"], "--h-range must be two integers"),
    (S6[:-2] + ["--h-range", "4"], "--h-range must be two integers"),
    (S6[:-2] + ["--harmonics", "513"], "an integer >= 1 and <= 512, got 513"),
    (S6[:-2] + ["--harmonics", "AUTO"], "--harmonics must be 'auto'"),
    (S6[:-2] + ["--harmonics", "1e3"], "--harmonics must be 'auto'"),
    (S6 + ["--mode", "1000"], "--mode must be between 1 and 10"),
    (S6 + ["--mode", "1.5"], "--mode: must be an integer >= 1, got '1.5'"),
    (S6 + ["--max-points", "1e3"],
     "--max-points: must be an integer >= 1 and <= 10000000, got '1e3'"),
    (S6 + ["--workers", "2.0"], "--workers: must be an integer >= 1 and <="),
    (S6 + ["--workers", ""], "--workers: must be an integer >= 1 and <="),
    (S6 + ["--retries", ""], "--retries: must be an integer >= 0 and <= 100"),
    (S6 + ["--retries", "1.5"], "--retries: must be an integer >= 0 and <= 100"),
    (S6 + ["--out", "good.h5/x.h5"], "Not a directory"),
    (S6 + ["--out", LONG], "File name too long"),
    (S6 + ["--out", "fifo.h5"], "is not a regular file (a FIFO, socket or device)"),
    (S6 + ["--set", "velocity=0.5=3"], "velocity must be a number"),
    (S6 + ["--executor", "dask", "--scheduler", "tcp://127.0.0.1:"], "a port in 0..65535"),
    (S6 + ["--executor", "dask", "--dashboard", "abc"], "--dashboard must end in :PORT"),
    (S6 + ["--executor", "dask", "--dashboard", "127.0.0.1:99999"], "a port in 0..65535"),
    (S6 + ["--stability"], "unrecognized arguments: --stability"),
    (B6[:4] + ["--values", "1:2:3"], "--values must be START:END"),
    (B6[:4] + ["--values", "1e400:2"], "--values must be two finite numbers"),
    (B6[:4] + ["--values", "nan:1"], "--values must be two finite numbers"),
    (B6[:4] + ["--values", "1,2"], "--values must be START:END"),
    (B6[:2] + ["--parameter", "velocity", "--values", "0:1"], "unknown parameter 'velocity'"),
    (B6 + ["--analysis", "sweep"], "invalid choice: 'sweep'"),
    (B6 + ["--analysis", "response", "--set", "force=0.1", "--frequency", "1:1"],
     "--frequency must have START != END"),
    (B6 + ["--mode", "5"], "unrecognized arguments: --mode 5"),
    (B6 + ["--harmonics", "600"], "an integer >= 1 and <= 512, got 600"),
    (B6 + ["--out", "foreign.h5"], "exists and is not a contband archive"),
    (B6[:2] + ["--parameter", "mass", "--values", "-1:1"], "0 < mass <= inf"),
    (B6[:2] + ["--parameter", "mass", "--values", "0:1"], "0 < mass <= inf"),
    (B6 + ["--set", "k3"], "--set expects NAME=VALUE"),
    (["resume", "good.h5", "--workers", "1e2"], "--workers: must be an integer >= 1"),
    (["resume", "good.h5", "--retries", "x"], "--retries: must be an integer >= 0"),
    (["resume", "foreign.h5"], "is not a contband archive (no format_version)"),
    (["resume", "fifo.h5"], "is not a regular file (a FIFO, socket or device)"),
    (["resume", "good.h5", "--executor", "dask", "--dashboard", "x"], "--dashboard must end"),
    (["resume", "good.h5", "other.h5"], "unrecognized arguments: other.h5"),
    (["resume", "good.h5", "--out", "x.h5"], "unrecognized arguments: --out x.h5"),
    (["resume", "good.h5/x"], "Not a directory"),
    (["resume", LONG], "File name too long"),
    (["info", "foreign.h5"], "is not a contband archive (no format_version)"),
    (["info", "fifo.h5"], "is not a regular file (a FIFO, socket or device)"),
    (["info", "good.h5", "other.h5"], "unrecognized arguments: other.h5"),
    (["info", "good.h5/x"], "Not a directory"),
    (["info", LONG], "File name too long"),
    (["info", "/dev/zero"], "is not a regular file (a FIFO, socket or device)"),
    (["plot", "good.h5", "--branch", "nosuch"], "--branch nosuch: not in good.h5"),
    (["plot", "good.h5", "--branch", ","], "--branch must name a branch or surface"),
    (["plot", "good.h5", "--branch", " , "], "--branch must name a branch or surface"),
    (["plot", "foreign.h5"], "is not a contband archive (no format_version)"),
    (["plot", "fifo.h5"], "is not a regular file (a FIFO, socket or device)"),
    (["plot", "good.h5", "--x", "u"], "has the column 'u'"),
    (["plot", "good.h5", "--y", "coefficients"], "has the column 'coefficients'"),
    (["plot", "good.h5", "--out", "good.h5"], "--out must end in .png"),
    (["plot", "good.h5", "--out", "x" * 300 + ".png"], "File name too long"),
    (["backbone", "duffing", "--tol", "1e-4.5"], "--tol: must be a number"),
    (["backbone", "duffing", "--tol", "1e-3,1e-4"], "--tol: must be a number"),
    (["backbone", "duffing", "--tol", "1_0"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "-0"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "1e-16"], "--tol: must be a relative tolerance"),
    (["backbone", "duffing", "--tol", "0x10"], "--tol: must be a number"),
    (["backbone", "duffing", "--threads", "1e1"], "--threads: must be an integer >= 1"),
    (["backbone", "duffing", "--threads", "0x2"], "--threads: must be an integer >= 1"),
    (["backbone", "duffing", "--threads", "4097"], "--threads: must be an integer >= 1"),
    (["sweep", "duffing", "--parameter", "k3", "--values", "0:1", "--threads", "-0"],
     "--threads: must be an integer >= 1"),
    (["reproduce", "--threads", "0"], "unrecognized arguments: --threads 0"),
    (["reproduce", "--tol", "0"], "unrecognized arguments: --tol 0"),
    (["verify", "good.h5", "--points", "x"], "points must be 'auto', 'all', 'special'"),
    (["modes", "duffing", "--count", "0"], "unrecognized arguments: --count 0"),
    (["backbone", "string", "--mode", "100000"], "--mode must be between 1 and 22"),
    (["response", "duffing", "--set", "force=0.1", "--frequency", "2"],
     "--frequency must be START:END"),
    (["sweep", "duffing", "--parameter", "k3", "--values", "0:1"],
     "one of the arguments --amplitude --frequency --free-frequency is required"),
]


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory):
    """An archive, a foreign HDF5 file and a FIFO, for the corpus."""
    import h5py

    d = tmp_path_factory.mktemp("corpus")
    cb.write(d / "good.h5", cb.backbone(_duffing(), (0.01, 0.5), max_points=5))
    with h5py.File(d / "foreign.h5", "w") as f:
        f["x"] = np.arange(3)
    os.mkfifo(d / "fifo.h5")
    return d


@pytest.mark.parametrize("argv, needle", CORPUS_CLI,
                         ids=[" ".join(a)[:80] for a, _ in CORPUS_CLI])
def test_cli_corpus_of_malformed_values(argv, needle, corpus_dir, monkeypatch, capsys):
    monkeypatch.chdir(corpus_dir)
    before = _snapshot(corpus_dir)
    assert main(argv) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert needle in err, err
    assert _snapshot(corpus_dir) == before


CORPUS_API = [
    ("backbone amplitude=(0, inf)", lambda: cb.backbone(_duffing(), (0, np.inf)),
     "amplitude must be a pair"),
    ("backbone amplitude=('0', '1')", lambda: cb.backbone(_duffing(), ("0", "1")),
     "amplitude must be a pair"),
    ("backbone amplitude=None", lambda: cb.backbone(_duffing(), None),
     "amplitude must be a pair"),
    ("backbone harmonics='5'", lambda: cb.backbone(_duffing(), (0, 1), harmonics="5"),
     "harmonics must be 'auto', an integer >= 1 and <= 512 or a HarmonicControl"),
    ("backbone max_points=True", lambda: cb.backbone(_duffing(), (0, 1), max_points=True),
     "max_points must be an integer"),
    ("backbone h_range=(4,)", lambda: cb.backbone(_duffing(), (0, 1), h_range=(4,)),
     "h_range must be a pair"),
    ("backbone h_range='4:8'", lambda: cb.backbone(_duffing(), (0, 1), h_range="4:8"),
     "h_range must be a pair"),
    ("backbone h_max=10**6", lambda: cb.backbone(_duffing(), (0, 1), h_max=10**6),
     "h_max must be an integer >= 1 and <= 512"),
    ("backbone mode=True", lambda: cb.backbone(_duffing(), (0, 1), mode=True),
     "mode must be an integer >= 1"),
    ("backbone ref_dof=0.5", lambda: cb.backbone(_duffing(), (0, 1), ref_dof=0.5),
     "ref_dof must be an integer"),
    ("backbone max_seconds=nan", lambda: cb.backbone(_duffing(), (0, 1),
                                                     max_seconds=float("nan")),
     "max_seconds must be a finite number > 0"),
    ("backbone resonance='x'", lambda: cb.backbone(_duffing(), (0, 1), resonance="x"),
     "resonance must be 'end' or 'follow'"),
    ("backbone foo=1", lambda: cb.backbone(_duffing(), (0, 1), foo=1),
     "backbone() got an unexpected keyword argument 'foo'; valid arguments: system"),
    ("backbone no amplitude", lambda: cb.backbone(_duffing()),
     "backbone() missing a required argument: 'amplitude'"),
    ("forced_response frequency=(nan, 1)", lambda: cb.forced_response(
        _duffing(force=0.1), (np.nan, 1)), "frequency must be a pair"),
    ("forced_response bar=2", lambda: cb.forced_response(_duffing(force=0.1), (0.5, 1),
                                                         bar=2),
     "forced_response() got an unexpected keyword argument 'bar'"),
    ("parameter_continuation values=(1, 2, 3)", lambda: cb.parameter_continuation(
        _duffing(), "k3", (1, 2, 3), amplitude=1), "k3 must be a pair"),
    ("parameter_continuation c=(-1, 2)", lambda: cb.parameter_continuation(
        _duffing(), "c", (-1, 2), amplitude=1), "outside the allowed range 0 <= c"),
    ("surface velocities=['0.1']", lambda: cb.surface(_string(), ["0.1", "0.2"]),
     "velocities[0] must be a finite number"),
    ("surface velocities 2-D", lambda: cb.surface(_string(), np.ones((2, 2))),
     "velocities must be a flat sequence"),
    ("surface 10**5 velocities", lambda: cb.surface(_string(), np.linspace(0, 0.9, 10**5)),
     "velocities must have at most 10000 entries"),
    ("resume workers=0", lambda: __import__("contband.io.resume").io.resume.resume(
        "w.h5", workers=0), "workers must be an integer >= 1 and <="),
    ("resume workers='x'", lambda: __import__("contband.io.resume").io.resume.resume(
        "w.h5", workers="x"), "workers must be an integer >= 1 and <="),
    ("resume retries=-1", lambda: __import__("contband.io.resume").io.resume.resume(
        "w.h5", retries=-1), "retries must be an integer >= 0 and <= 100"),
    ("resume threads=0", lambda: __import__("contband.io.resume").io.resume.resume(
        "w.h5", threads=0), "threads must be an integer >= 1 and <= 4096"),
    ("resume path=None", lambda: __import__("contband.io.resume").io.resume.resume(None),
     "archive must be a file name"),
    ("run_tasks retries=1.5", lambda: __import__("contband.execution").execution.run_tasks(
        [], retries=1.5), "retries must be an integer >= 0 and <= 100"),
    ("run_tasks workers=True", lambda: __import__("contband.execution").execution.run_tasks(
        [], workers=True), "workers must be an integer >= 1"),
    ("write None", lambda: cb.write("e.h5", None), "branches must be a Branch"),
    ("write {'a': br}", lambda: cb.write("e.h5", {"a": _br()}), "branches must be a Branch"),
    ("load None", lambda: cb.load(None), "path must be a file name"),
    ("time_history n_samples=True", lambda: cb.time_history(_br().points[-1],
                                                            n_samples=True),
     "n_samples must be an integer"),
    ("Duffing k3=1j", lambda: cb.Duffing(k3=1j), "k3 must be a number"),
    ("Duffing k3=[1]", lambda: cb.Duffing(k3=[1]), "k3 must be a number"),
    ("HarmonicBalance n_harmonics=True", lambda: cb.HarmonicBalance(_duffing(), True),
     "n_harmonics must be an integer"),
    ("HarmonicControl tol=2", lambda: cb.HarmonicControl(tol=2),
     "tol must be a relative tolerance >= 1e-13 and <= 0.5, got 2"),
    ("Surface.from_tables of a backbone", lambda: cb.Surface.from_tables(cb.load("w.h5")),
     "the archive holds no surface 'surface'"),
]


@pytest.mark.parametrize("call, needle", [c[1:] for c in CORPUS_API],
                         ids=[c[0] for c in CORPUS_API])
def test_api_corpus_of_malformed_values(call, needle, api_dir, monkeypatch):
    test_api_bad_input_everywhere(call, needle, api_dir, monkeypatch)


# -- issue 16's edges: types, bounds, caps and options without effect ------------------------
def _linear(name):
    from contband.systems import linear

    return getattr(linear, name)


def _subharmonic(*args):
    from contband.systems.subharmonic import Subharmonic

    return Subharmonic(*args)


def _systems():
    """Every built-in model class with one float parameter (and one integer where it has)."""
    from contband.systems.fluid.modal_state import ModalStateBand

    return [(cb.Duffing, "k3", None), (cb.CoupledDuffing, "k", None),
            (cb.VacuumString, "velocity", "n_elements"),
            (cb.KirchhoffString, "velocity", "n_modes"),
            (cb.BandInAir, "velocity", "mesh_level"),
            (ModalStateBand, "air_density", "n_modes")]


#: Not a number where a model's number is meant (the CLI's --set converts text, the API not).
_NOT_NUMBERS = [("'1'", "1"), ("True", True), ("np.True_", np.True_), ("1j", 1j),
                ("[0.5]", [0.5]), ("np.array([0.5])", np.array([0.5])), ("None", None),
                ("nan", float("nan")), ("inf", float("inf")), ("b'1'", b"1")]
EDGE_API = [
    (f"{cls.__name__} {par}={label}", (lambda c=cls, p=par, v=value: c(**{p: v})),
     f"{par} must be a")
    for cls, par, _ in _systems() for label, value in _NOT_NUMBERS
] + [
    (f"{cls.__name__} {par}={label}", (lambda c=cls, p=par, v=value: c(**{p: v})),
     f"{par} must be an integer")
    for cls, _, par in _systems() if par for label, value in
    [("'4'", "4"), ("4.5", 4.5), ("True", True), ("4+0j", 4 + 0j), ("[4]", [4])]
] + [
    ("VacuumString strain=b'moderate'", lambda: cb.VacuumString(strain=b"moderate"),
     "strain in {green_lagrange, moderate}"),
    ("with_params k3='2'", lambda: _duffing().with_params(k3="2"), "k3 must be a number"),
    ("Subharmonic ratio=True", lambda: _subharmonic(_duffing(), True),
     "ratio must be an integer >= 1 and <= 64"),
    ("Subharmonic ratio=10**6", lambda: _subharmonic(_duffing(), 10**6),
     "ratio must be an integer >= 1 and <= 64"),
    ("Subharmonic of a string name", lambda: _subharmonic("duffing"),
     "system must be a contband System"),
    ("parameter_continuation values=('1', '2')", lambda: cb.parameter_continuation(
        _duffing(), "k3", ("1", "2"), amplitude=1), "k3"),
    # counts and sizes without an upper bound (item 3)
    ("NewtonOptions max_iter=10**9", lambda: cb.NewtonOptions(max_iter=10**9),
     "newton max_iter must be an integer >= 1 and <= 1000"),
    ("NewtonOptions tol='1e-8'", lambda: cb.NewtonOptions(tol="1e-8"), "newton tol"),
    ("StepOptions max_points=10**9", lambda: cb.StepOptions(max_points=10**9),
     "max_points must be an integer >= 1 and <= 10000000"),
    ("StepOptions target_iterations=10**6", lambda: cb.StepOptions(target_iterations=10**6),
     "target_iterations must be an integer >= 1 and <= 1000"),
    ("StepOptions ds='0.1'", lambda: cb.StepOptions(ds="0.1"), "ds must be a finite number"),
    ("HarmonicControl h_max=10**4", lambda: cb.HarmonicControl(h_max=10**4),
     "h_max must be an integer >= 1 and <= 512"),
    ("HarmonicControl patience=10**9", lambda: cb.HarmonicControl(patience=10**9),
     "patience must be an integer >= 0 and <= 10000000"),
    ("HarmonicControl report_every=10**9", lambda: cb.HarmonicControl(report_every=10**9),
     "report_every must be an integer >= 1 and <= 10000000"),
    ("HarmonicControl.fixed('7')", lambda: cb.HarmonicControl.fixed("7"),
     "harmonics must be an integer >= 1 and <= 512"),
    ("Limits stall_failures=11", lambda: cb.analyses.limits.Limits(stall_failures=11),
     "stall_failures must be an integer >= 1 and <= 10"),
    ("Limits stall_points=10**9", lambda: cb.analyses.limits.Limits(stall_points=10**9),
     "stall_points must be an integer >= 1 and <= 10000000"),
    ("Limits stall_step='x'", lambda: cb.analyses.limits.Limits(stall_step="x"),
     "stall_step must be a finite number"),
    ("backbone max_seconds=1e30", lambda: cb.backbone(_duffing(), (0, 1), max_seconds=1e30),
     "max_seconds must be a finite number > 0 and <= 1e+07"),
    ("backbone max_points=10**9", lambda: cb.backbone(_duffing(), (0, 1), max_points=10**9),
     "max_points must be an integer >= 1 and <= 10000000"),
    ("surface workers=10**6", lambda: cb.surface(_string(), [0.1], workers=10**6),
     "workers must be an integer >= 1 and <="),
    # caps said, not applied without a word (item 4)
    ("linear_modes n_modes=10**6", lambda: cb.linear_modes(_string(), n_modes=10**6),
     "n_modes must be an integer >= 1 and <= 14 (model 'string' has 14 DOFs)"),
    ("linear_modes n_modes=2 of duffing", lambda: cb.linear_modes(_duffing(), n_modes=2),
     "n_modes must be an integer >= 1 and <= 1"),
    ("frequency_ratios n_modes=100", lambda: cb.systems.linear.frequency_ratios(
        _string(), 100), "n_modes must be an integer >= 1 and <= 14"),
    ("BandInAir modal n_modes beyond the mesh", lambda: cb.BandInAir(
        mesh_level=0, formulation="modal", n_modes=5000),
     "n_modes must be 0 (all) or an integer >= 1 and <= 651"),
    ("coupled_mode max_iter=10**9", lambda: _linear("coupled_mode")(
        cb.BandInAir(mesh_level=0), max_iter=10**9),
     "max_iter must be an integer >= 1 and <= 1000"),
    ("coupled_mode mode='1'", lambda: _linear("coupled_mode")(cb.BandInAir(mesh_level=0),
                                                              mode="1"),
     "mode must be an integer >= 1 and <= 22"),
    ("coupled_mode tol=2", lambda: _linear("coupled_mode")(cb.BandInAir(mesh_level=0), tol=2),
     "tol must satisfy 0 < tol < 1"),
    ("ModalStateBand.from_band n_modes=4.5", lambda: __import__(
        "contband.systems.fluid.modal_state").systems.fluid.modal_state.ModalStateBand
     .from_band(cb.BandInAir(mesh_level=0), 4.5), "n_modes must be an integer"),
    # options without effect (item 1)
    ("backbone Continuer instance with max_points", lambda: cb.backbone(
        _duffing(), (0.01, 1), continuer=cb.PseudoArclength(), max_points=5),
     "max_points cannot be used with a Continuer instance as continuer"),
    ("forced_response Continuer instance with step, newton", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), continuer=cb.NaturalParameter(),
        step=cb.StepOptions(ds=0.01), newton=cb.NewtonOptions()),
     "step, newton cannot be used with a Continuer instance"),
    ("parameter_continuation Continuer instance with step", lambda: cb.parameter_continuation(
        _duffing(), "k3", (1, 2), amplitude=1, continuer=cb.PseudoArclength(),
        step=cb.StepOptions(ds=0.01)), "step cannot be used with a Continuer instance"),
    ("surface Continuer instance with newton", lambda: cb.surface(
        _string(), [0.1], continuer=cb.PseudoArclength(), newton=cb.NewtonOptions()),
     "newton cannot be used with a Continuer instance"),
    ("surface workers=2 without a runner", lambda: cb.surface(_string(), [0.1], workers=2),
     "workers = 2 needs a parallel runner"),
    ("backbone harmonics=7 h_range=(4, 8)", lambda: cb.backbone(
        _duffing(), (0, 1), harmonics=7, h_range=(4, 8)),
     "h_range applies to harmonics='auto' only; with harmonics=7 the count is fixed"),
    ("backbone harmonics=7 h_range=(4, 32)", lambda: cb.backbone(
        _duffing(), (0, 1), harmonics=7, h_range=(4, 32)), "h_range applies to"),
    ("backbone HarmonicControl h_range", lambda: cb.backbone(
        _duffing(), (0, 1), harmonics=cb.HarmonicControl(), h_range=(4, 8)),
     "h_range cannot be used with a HarmonicControl"),
    ("backbone harmonics=7 h_max=10", lambda: cb.backbone(
        _duffing(), (0, 1), harmonics=7, h_max=10),
     "h_max (the harmonic budget) applies to an adaptive count only"),
    ("backbone fixed HarmonicControl h_max", lambda: cb.backbone(
        _duffing(), (0, 1), harmonics=cb.HarmonicControl.fixed(7), h_max=10),
     "h_max (the harmonic budget) applies to an adaptive count only"),
    ("forced_response harmonics=5 h_range", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), harmonics=5, h_range=(4, 32)), "h_range applies to"),
    ("forced_response harmonics=5 h_max=8", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), harmonics=5, h_max=8), "h_max (the harmonic budget)"),
    ("parameter_continuation harmonics=5 h_range", lambda: cb.parameter_continuation(
        _duffing(), "k3", (1, 2), amplitude=1, harmonics=5, h_range=(4, 8)),
     "h_range applies to"),
    ("parameter_continuation forced mode=1", lambda: cb.parameter_continuation(
        _duffing(force=0.1), "k3", (1, 2), frequency=1.0, mode=1),
     "mode applies to a free vibration"),
    ("fold_continuation harmonics=5 h_range", lambda: cb.fold_continuation(
        _fr(), "force", (0, 1), harmonics=5, h_range=(4, 8)), "h_range applies to"),
    ("fold_continuation harmonics=None h_max", lambda: cb.fold_continuation(
        _fr(), "force", (0, 1), harmonics=None, h_max=8), "h_max (the harmonic budget)"),
    ("fold_continuation Point start at='LP2'", lambda: cb.fold_continuation(
        _fr().points[1], "force", (0, 1), at="LP2", system=_duffing(c=0.1, force=0.1)),
     "at selects a point of a branch start"),
    ("fold_continuation Branch start system=", lambda: cb.fold_continuation(
        _fr(), "force", (0, 1), system=_duffing(c=0.1, force=0.1)),
     "system applies to a Point start only"),
    ("supercritical_backbone harmonics=8 h_range", lambda: cb.supercritical_backbone(
        _string(), (0.001, 0.01), harmonics=8, h_range=(4, 8)), "h_range applies to"),
    ("supercritical_backbone HarmonicControl", lambda: cb.supercritical_backbone(
        _string(), (0.001, 0.01), harmonics=cb.HarmonicControl()),
     "harmonics must be 'auto' or an integer >= 1"),
    ("surface harmonics=5 h_range", lambda: cb.surface(
        _string(), [0.1], harmonics=5, h_range=(4, 8)), "h_range applies to"),
    ("surface harmonics=5 h_max=8", lambda: cb.surface(_string(), [0.1], harmonics=5, h_max=8),
     "h_max (the harmonic budget)"),
    # band parameters without effect in the chosen formulation (issue 16's follow-up)
    ("BandInAir full n_modes=20", lambda: cb.BandInAir(formulation="full", n_modes=20),
     "n_modes = 20 applies only with formulation = modal; got formulation = full"),
    ("BandInAir decomposed modal_damping", lambda: cb.BandInAir(
        modal_damping="diagonal", radiation="all"),
     "modal_damping = diagonal applies only with formulation = modal; got formulation = "
     "decomposed"),
    ("BandInAir modal diagonal without radiation", lambda: cb.BandInAir(
        formulation="modal", n_modes=10, modal_damping="diagonal"),
     "modal_damping = diagonal applies only with radiation other than none"),
    ("BandInAir modal all modes static_correction=no", lambda: cb.BandInAir(
        formulation="modal", static_correction="no"),
     "static_correction = no applies only with a truncated mode set (n_modes >= 1; 0 = all "
     "modes); got n_modes = 0"),
    ("BandInAir modal fluid_solver=direct", lambda: cb.BandInAir(
        formulation="modal", fluid_solver="direct"),
     "fluid_solver = direct applies only with formulation = decomposed; got formulation = "
     "modal"),
    ("BandInAir.with_params away from modal", lambda: cb.BandInAir(
        mesh_level=0, formulation="modal", n_modes=8).with_params(formulation="full"),
     "n_modes = 8 applies only with formulation = modal; got formulation = full"),
]

EDGE_CLI = [
    (["modes", "string", "--n-modes", "100"],
     "--n-modes must be an integer >= 1 and <= 22 (model 'string' has 22 DOFs)"),
    (["modes", "duffing", "--n-modes", "2"], "--n-modes must be an integer >= 1 and <= 1"),
    (["backbone", "duffing", "--max-seconds", "1e30"],
     "--max-seconds: must be a number > 0 and <= 1e+07"),
    (["backbone", "duffing", "--set", "k3=0x10"], "k3 must be a number"),
    (["backbone", "string", "--set", "n_elements=1e400"], "n_elements must be an integer"),
    (["backbone", "duffing", "--harmonics", "7", "--h-max", "10"],
     "--h-max (the harmonic budget) applies to --harmonics auto only"),
    (["response", "duffing", "--set", "force=0.1", "--harmonics", "5", "--h-max", "8"],
     "--h-max (the harmonic budget) applies to --harmonics auto only"),
    (SURF + ["--harmonics", "5", "--h-max", "8"], "--h-max (the harmonic budget) applies"),
    (BAT + ["--harmonics", "5", "--h-max", "8"], "--h-max (the harmonic budget) applies"),
    (["sweep", "duffing", "--set", "force=0.1", "--parameter", "k", "--values", "1:2",
      "--frequency", "1", "--mode", "1"], "--mode cannot be used with --frequency"),
    (["verify", "good.h5", "--tol", "2"], "--tol"),
    (["verify", "good.h5", "--periods", "5000"], "--periods: must be an integer >= 1 and <= 1000"),
    (["verify", "good.h5", "--threads", "100000"], "--threads: must be an integer >= 1 and <="),
    # --plot names a file with a figure extension in every command (item 5)
    (SURF + ["--plot", "p"], "--plot p: the extension must be one of .png, .pdf, .svg"),
    (SURF + ["--plot", "p.txt"], "--plot p.txt: the extension must be one of"),
    (BAT + ["--plot", "p"], "--plot p: the extension must be one of .png, .pdf, .svg"),
    (["backbone", "duffing", "--plot", "p"], "--plot p: the extension must be one of"),
    (["response", "duffing", "--set", "force=0.1", "--plot", "p"],
     "--plot p: the extension must be one of"),
    # band parameters without effect in the chosen formulation
    (["modes", "band", "--set", "formulation=full", "--set", "fluid_solver=direct"],
     "fluid_solver = direct applies only with formulation = decomposed; got formulation = "
     "full"),
    (["backbone", "band", "--set", "static_correction=no"],
     "static_correction = no applies only with formulation = modal; got formulation = "
     "decomposed"),
    (["response", "band", "--set", "force=0.5", "--set", "n_modes=40"],
     "n_modes = 40 applies only with formulation = modal; got formulation = decomposed"),
]


@pytest.mark.parametrize("call, needle", [c[1:] for c in EDGE_API],
                         ids=[c[0] for c in EDGE_API])
def test_api_edges(call, needle, api_dir, monkeypatch):
    test_api_bad_input_everywhere(call, needle, api_dir, monkeypatch)


@pytest.mark.parametrize("argv, needle", EDGE_CLI, ids=[" ".join(a)[:80] for a, _ in EDGE_CLI])
def test_cli_edges(argv, needle, corpus_dir, monkeypatch, capsys):
    test_cli_corpus_of_malformed_values(argv, needle, corpus_dir, monkeypatch, capsys)


def test_no_false_refusals_at_the_edges(capsys):
    """What the edges must still accept: numpy scalars, 0-d arrays, ints, text on the CLI."""
    assert cb.Duffing(k3=np.float32(0.5), k=np.array(2.0), mass=1).p["k"] == 2.0
    assert cb.VacuumString(n_elements=np.int64(6), velocity=1).p["n_elements"] == 6
    assert cb.VacuumString(n_elements=6.0).p["n_elements"] == 6
    assert cb.VacuumString(strain="moderate").p["strain"] == "moderate"
    # a band parameter named at its default, where it has no effect: accepted
    band = cb.BandInAir(mesh_level=0, formulation="full", n_modes=0, fluid_solver="reduced",
                        modal_damping="full", static_correction="yes")
    assert band.with_params(velocity=0.5).formulation == "full"
    assert cb.NewtonOptions(max_iter=1000).max_iter == 1000
    assert cb.StepOptions(max_points=10_000_000).max_points == 10_000_000
    assert cb.HarmonicControl(h_start=512, h_min=512, h_max=512, tol=None).h_max == 512
    assert cb.analyses.limits.Limits(stall_failures=10, max_seconds=1e7).stall_failures == 10
    assert len(cb.linear_modes(_duffing()).omega) == 1  # the default: the model's one mode
    assert len(cb.linear_modes(_string(), 14).omega) <= 14
    p = cb.Duffing.parameters[0]
    assert cb.Duffing().parameter("k3").parse("1e-1") == 0.1 and p.parse(" 2 ") == 2.0
    assert cb.VacuumString.parameter("n_elements").parse("8") == 8
    assert main(["params", "duffing"]) == 0
    # the free-frequency sweep starts from the backbone of --mode: accepted (was refused)
    assert main(["sweep", "duffing", "--parameter", "k3", "--values", "1:1.2",
                 "--free-frequency", "1.05", "--mode", "1", "--max-points", "3",
                 "--quiet"]) != 2
    ctl = cb.HarmonicControl(h_start=4, h_min=4, h_max=12)
    b = cb.backbone(_duffing(), (0.01, 0.5), harmonics=ctl, h_max=8, max_points=3)
    assert b.settings["h_max"] == 8  # the budget of an adaptive control: used
    b = cb.backbone(_duffing(), (0.01, 0.5), h_range=(4, 8), max_points=3)
    assert b.settings["h_max"] == 8
    cont = cb.PseudoArclength(step=cb.StepOptions(max_points=5))
    assert len(cb.backbone(_duffing(), (0.01, 1), continuer=cont)) == 5  # its own options
    assert main(["backbone", "duffing", "--set", "k3=0.5", "--amplitude", "0.1:0.2",
                 "--max-points", "3", "--quiet"]) == 1  # MAX_POINTS: ran, not refused
    capsys.readouterr()


# -- one bound per quantity: the command line and the API refuse at the same value ------------
def _verify_api(**kw):
    return cb.verify(cb.backbone(_duffing(), (0.01, 0.5), max_points=3), **kw)


def _tasks(n):
    from contband.execution import Task, run_tasks

    return run_tasks([Task(dict, {"x": 1.0}, f"t{i}") for i in range(n)])


_LEVELS = ",".join(f"{0.5 + 1e-5 * i:.5f}" for i in range(10_001))
#: (quantity, argv, api call, the text both one-line refusals hold)
SAME_BOUND = [
    ("harmonics", ["backbone", "duffing", "--harmonics", "513"],
     lambda: cb.backbone(_duffing(), (0, 1), harmonics=513),
     "an integer >= 1 and <= 512, got 513"),
    ("harmonics (HarmonicControl.fixed)", ["response", "duffing", "--set", "force=0.1",
                                           "--harmonics", "513"],
     lambda: cb.HarmonicControl.fixed(513), "an integer >= 1 and <= 512, got 513"),
    ("h_max", ["backbone", "duffing", "--h-max", "513"],
     lambda: cb.backbone(_duffing(), (0, 1), h_max=513), "an integer >= 1 and <= 512, got"),
    ("h_range", ["backbone", "duffing", "--h-range", "4:513"],
     lambda: cb.backbone(_duffing(), (0, 1), h_range=(4, 513)), "<= 512"),
    ("max_points", ["backbone", "duffing", "--max-points", "10000001"],
     lambda: cb.backbone(_duffing(), (0, 1), max_points=10_000_001),
     "must be an integer >= 1 and <= 10000000, got"),
    ("tol above", ["backbone", "duffing", "--tol", "0.6"],
     lambda: cb.backbone(_duffing(), (0, 1), tol=0.6),
     "must be a relative tolerance >= 1e-13 and <= 0.5, got"),
    ("tol below round-off", ["sweep", "duffing", "--parameter", "k3", "--values", "1:2",
                             "--tol", "1e-14"],
     lambda: cb.parameter_continuation(_duffing(), "k3", (1, 2), amplitude=1, tol=1e-14),
     "must be a relative tolerance >= 1e-13 and <= 0.5, got"),
    ("eps2", ["response", "duffing", "--set", "force=0.1", "--eps2", "0.7"],
     lambda: cb.forced_response(_duffing(force=0.1), (0.5, 2), eps2=0.7),
     "must be a relative tolerance >= 1e-13 and <= 0.5, got"),
    ("HarmonicControl tol", ["backbone", "duffing", "--tol", "0.9"],
     lambda: cb.HarmonicControl(tol=0.9), "must be a relative tolerance >= 1e-13 and <= 0.5"),
    ("verify tol", ["verify", "good.h5", "--tol", "0.7"], lambda: _verify_api(tol=0.7),
     "must be a relative tolerance >= 1e-13 and <= 0.5, got"),
    ("verify periods", ["verify", "good.h5", "--periods", "1001"],
     lambda: _verify_api(periods=1001), "must be an integer >= 1 and <= 1000, got"),
    ("retries", BAT + ["--retries", "101"],
     lambda: __import__("contband.execution").execution.run_tasks([], retries=101),
     "must be an integer >= 0 and <= 100, got"),
    ("tasks", BAT + ["--count", "10001"], lambda: _tasks(10_001), "10000"),
    ("surface levels", SURF + ["--frequencies", _LEVELS],
     lambda: cb.surface(_string(), [0.1], frequencies=[0.5 + 1e-5 * i for i in range(10_001)]),
     "at most 10000"),
]


@pytest.mark.parametrize("argv, call, needle", [c[1:] for c in SAME_BOUND],
                         ids=[c[0] for c in SAME_BOUND])
def test_cli_and_api_refuse_at_the_same_bound(argv, call, needle, corpus_dir, monkeypatch,
                                              capsys):
    test_cli_corpus_of_malformed_values(argv, needle, corpus_dir, monkeypatch, capsys)
    test_api_bad_input_everywhere(call, needle, corpus_dir, monkeypatch)


def test_the_command_line_uses_the_analyses_bounds():
    """Each bound is defined once, where its quantity lives, and the CLI takes it from there."""
    from contband.analyses import harmonic_control, limits, verify
    from contband.cli import _common, _execution
    from contband.cli import verify as cli_verify
    from contband.continuation import options
    from contband.discretizations import harmonic_balance
    from contband.execution import MAX_RETRIES, MAX_TASKS

    assert _common.MAX_HARMONICS is harmonic_balance.MAX_HARMONICS == 512
    # the discretization holds the error estimate of H = 512: H' = 512 + 512 // 4
    assert harmonic_balance.MAX_DISCRETIZATION_HARMONICS == 640
    assert harmonic_control.MAX_HARMONICS is limits.MAX_HARMONICS is _common.MAX_HARMONICS
    assert _common.MAX_POINTS is options.MAX_POINTS == 10_000_000
    assert _common.TOL_RANGE is harmonic_control.TOL_RANGE
    assert _execution.MAX_RETRIES is MAX_RETRIES and _common.MAX_TASKS is MAX_TASKS
    assert cli_verify.MAX_PERIODS is verify.MAX_PERIODS
    # the largest values are accepted on both sides
    assert _common.parse_harmonics("512") == 512 and _common.parse_h_range("4:512") == (4, 512)
    assert _common.max_points("10000000") == 10_000_000
    assert _common.tolerance("0.5") == 0.5 and _common.tolerance("1e-13") == 1e-13
    assert cb.HarmonicControl(tol=0.5).tol == 0.5 and cb.HarmonicControl.kl09(1e-13).tol == 1e-13


# -- the settings of a HarmonicControl that a fixed count never uses (follow-up of issue 16) --
def _fixed(**kw):
    import dataclasses

    return dataclasses.replace(cb.HarmonicControl.fixed(7, 1e-4), **kw)


UNUSED_CONTROL = [
    ("backbone fixed patience", lambda: cb.backbone(_duffing(), (0, 1),
                                                    harmonics=_fixed(patience=2)),
     "patience applies only to an adaptive count (h_min < h_max); got h_min = h_max = 7"),
    ("forced_response fixed low", lambda: cb.forced_response(
        _duffing(force=0.1), (0.5, 2), harmonics=_fixed(low=0.1)),
     "low applies only to an adaptive count (h_min < h_max); got h_min = h_max = 7"),
    ("parameter_continuation fixed verify_every", lambda: cb.parameter_continuation(
        _duffing(), "k3", (1, 2), amplitude=1, harmonics=_fixed(verify_every=3)),
     "verify_every applies only to an adaptive count"),
    ("fold_continuation fixed patience", lambda: cb.fold_continuation(
        _fr(), "force", (0, 1), harmonics=_fixed(patience=1)),
     "patience applies only to an adaptive count"),
    ("surface fixed verify_every=0", lambda: cb.surface(
        _string(), [0.1], harmonics=_fixed(verify_every=0)),
     "verify_every applies only to an adaptive count"),
    ("backbone kl09 verify_every", lambda: cb.backbone(_duffing(), (0, 1), harmonics=__import__(
        "dataclasses").replace(cb.HarmonicControl.kl09(), verify_every=5)),
     "verify_every applies only to criterion='error' (the accuracy contract); got "
     "criterion='eps2'"),
]


@pytest.mark.parametrize("call, needle", [c[1:] for c in UNUSED_CONTROL],
                         ids=[c[0] for c in UNUSED_CONTROL])
def test_unused_harmonic_control_settings_are_refused(call, needle, api_dir, monkeypatch):
    test_api_bad_input_everywhere(call, needle, api_dir, monkeypatch)


def test_harmonic_control_settings_with_an_effect_stay_allowed():
    """What a fixed or [KL09] count does use is accepted: tol, report_every, the adaptive
    settings of an adaptive control, the defaults of a fixed one."""
    d = _duffing()
    b = cb.backbone(d, (0.01, 0.5), harmonics=_fixed(report_every=2), max_points=4)
    assert b.settings["tol"] == 1e-4 and len(b) == 4  # every point checked against tol
    assert cb.backbone(d, (0.01, 0.5), harmonics=7, tol=1e-6, max_points=3).settings["tol"] \
        == 1e-6
    ctl = cb.HarmonicControl(patience=2, low=0.1, verify_every=3)
    assert len(cb.backbone(d, (0.01, 0.5), harmonics=ctl, max_points=3)) == 3
    kl = __import__("dataclasses").replace(cb.HarmonicControl.kl09(), patience=2, low=0.1)
    assert len(cb.backbone(d, (0.01, 0.5), harmonics=kl, max_points=3)) == 3
    assert cb.HarmonicControl.fixed(7).unused_settings() == []


def test_the_largest_harmonic_count_runs_and_its_memory_is_that_of_its_estimate(monkeypatch):
    """H = 512 (the bound) runs: its error estimate needs H' = 639 > 512 harmonics, which the
    discretization holds; the memory checked is the estimate's (it was H's, 1.6 times less)."""
    b = cb.backbone(_duffing(), (0.01, 0.5), harmonics=512, tol=1e-4, max_points=2)
    assert len(b) == 2 and b.points[-1].data["harmonics"] == 512
    assert b.points[-1].data["tolerance_met"]  # estimated at 639 harmonics
    monkeypatch.setenv("CONTBAND_MEMORY_LIMIT", "20GiB")  # the string: 18.9 GiB at 512
    with pytest.raises(cb.ResourceError, match=r"22 DOFs, 640 harmonics: the error estimate "
                                               r"of 512\) needs about 29.6 GiB"):
        cb.backbone(cb.VacuumString(), (0, 0.01), harmonics=512)


def test_the_go_on_hint_never_offers_more_than_max_harmonics():
    """A branch ended at its harmonic budget is offered a larger one, at most 512; none at 512."""
    from contband._core.status import Status
    from contband.cli.trace import continue_hint

    b = cb.Branch(name="b", status=Status.MAX_HARMONICS)
    for h_max, hint in ((32, "--h-max 48"), (500, "--h-max 512"), (512, "")):
        b.settings["h_max"] = h_max
        got = continue_hint(b, ["backbone", "duffing", "--h-max", str(h_max)])
        assert got.endswith(hint) and (hint or got == ""), got
