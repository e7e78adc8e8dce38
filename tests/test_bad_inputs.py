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
    return {(p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in path.iterdir()}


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
    (["backbone", "duffing", "--harmonics", "65"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--harmonics", "-3"], "--harmonics must be 'auto' or an integer"),
    (["backbone", "duffing", "--h-range", "4.5:8"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "8:4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "0:4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "4"], "--h-range must be two integers"),
    (["backbone", "duffing", "--h-range", "4:100"], "--h-range must be two integers"),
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
    (["modes", "string", "--n-modes", "-2"], "--n-modes: must be an integer >= 1"),
    (["modes", "nosuchmodel"], "valid models"),
    (["modes", "band", "--set", "mesh_lvl=0"], "unknown parameter(s) mesh_lvl"),
    (["modes", "band", "--set", "mesh_level=6"], "needs about"),
    (["modes", "string", "--set", "velocity=-1"], "0 <= velocity <= 5"),
    # reproduce
    (["reproduce", "--quick", "--full"], "not allowed with argument --quick"),
    (["reproduce", "--sections", "linear,nope"], "sections must be among linear"),
    (["reproduce", "--sections", ","], "sections must be among"),
    (["reproduce", "--workers", "0"], "--workers: must be an integer in 1.."),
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
    proc = subprocess.Popen(_cli("modes", "band", "--set", "mesh_level=2"), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # imports, mesh (0.3 s), then the factorization
    assert proc.poll() is None
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    waited = time.perf_counter() - t0
    assert proc.returncode == 130
    assert err.strip() == "contband: interrupted (SIGINT)"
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
