"""Output a person can read: tables, plots, parameter lists and help (issue 10)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import contband as cb
from contband import quantities
from contband.cli import main
from contband.cli.params import table
from contband.plotting import save_plot, smooth


def _rows(text: str, header_start: str = "    # label"):
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(header_start))
    rows = []
    for ln in lines[i + 1:]:
        if not ln[:5].strip().isdigit():
            break
        rows.append(ln)
    return lines[i].split(), rows


def test_sweep_table_shows_the_continued_parameter(capsys):
    assert main(["sweep", "string", "--parameter", "velocity", "--values", "0:0.3",
                 "--amplitude", "0.002", "--quiet"]) == 0
    head, rows = _rows(capsys.readouterr().out)
    assert head[2:5] == ["V", "F", "A/L"]
    v = [float(r.split()[-5]) for r in rows]
    assert v[0] == 0.0 and v[-1] == pytest.approx(0.3) and np.all(np.diff(v) > 0)


def test_fold_curve_table_shows_the_force_at_the_cusp(capsys):
    assert main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.2", "--frequency",
                 "0.5:2", "--harmonics", "5", "--fold-in", "force", "--fold-values",
                 "0.03:0.4", "--quiet"]) == 0
    out = capsys.readouterr().out
    fold = out[out.index("branch 'fold_force'"):]
    head, rows = _rows(fold)
    assert head[2:4] == ["force[N]", "omega[rad/s]"]
    m = re.search(r"CP@(\d+) \(force=([0-9.]+), omega=([0-9.]+)", fold)
    # the summary's cusp is the table's CP row, the least force printed (its value:
    # test_cli_io.py's regression pin)
    cp = next(r.split() for r in rows if r.split()[0] == m.group(1))
    assert cp[1] == "CP" and cp[2:4] == [m.group(2), m.group(3)]
    assert float(cp[2]) == min(float(r.split()[-5]) for r in rows)


def test_stability_column(capsys):
    assert main(["response", "duffing", "--set", "c=0.1", "--set", "force=0.2", "--frequency",
                 "0.5:2", "--harmonics", "5", "--stability", "--quiet"]) == 0
    head, rows = _rows(capsys.readouterr().out)
    assert head[-1] == "stable"
    flags = [r.split()[-1] for r in rows]
    assert set(flags) == {"yes", "no"}  # the middle branch between the folds is unstable


def test_eps2_above_the_tolerance_is_flagged(capsys):
    main(["backbone", "duffing", "--h-range", "1:1", "--amplitude", "0.01:30", "--eps2",
          "0.001", "--quiet"])
    out = capsys.readouterr().out
    assert "e-02!" in out and "! marks the points that miss the tolerance 0.001" in out


@pytest.mark.parametrize("model", ["duffing", "string", "band", "coupled_duffing"])
def test_params_lists_every_parameter(model, capsys):
    from contband.cli._common import model_class

    cls = model_class(model)
    assert main(["params", model]) == 0
    text = capsys.readouterr().out
    assert text == table(model) + "\n"
    head, *lines = text.splitlines()[1:]
    col = head.index("continuable")
    assert [ln.split()[0] for ln in lines] == [p.name for p in cls.parameters]
    for ln, p in zip(lines, cls.parameters):
        assert ln[col:col + 11].strip() == ("yes" if p.name in cls.continuable else "no")
        assert f" {p.unit} " in ln


def test_help_names_the_defaults_and_version(capsys):
    from contband.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["backbone", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("(default: 4:32)", "(default: auto)", "(default: 1)",
                   "default: 1e-4", "the paper uses 0.1"):
        assert needle in text
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"contband {cb.__version__}"


def test_smooth_curve_passes_through_every_point_without_overshoot():
    t = np.linspace(0, 1, 9)
    x, y = np.cos(3 * t), np.sin(5 * t)  # turns in x and y, like a response with folds
    dx, dy, seg = smooth(x, y)
    assert dx.size >= 12 * (t.size - 1)
    for i in range(t.size):  # every point is on the curve
        assert np.min(np.hypot(dx - x[i], dy - y[i])) < 1e-12
    for i in range(t.size - 1):  # between two points, within their range (PCHIP)
        k = seg == i
        for a, b in ((dx[k], x), (dy[k], y)):
            assert a.min() >= min(b[i], b[i + 1]) - 1e-12
            assert a.max() <= max(b[i], b[i + 1]) + 1e-12


def _labels(fig):
    ax = fig.axes[0]
    return (ax.get_xlabel(), ax.get_ylabel(), ax.get_title(),
            [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else [])


def test_plot_labels_legend_and_markers(tmp_path, monkeypatch):
    import matplotlib.figure

    seen = []
    orig = matplotlib.figure.Figure.savefig

    def keep(self, *a, **k):
        seen.append(self)
        return orig(self, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    r = cb.forced_response(cb.Duffing(c=0.1, force=0.2), (0.5, 2), harmonics=5, stability=True)
    save_plot(r, tmp_path / "r.png")
    xl, yl, title, legend = _labels(seen[-1])
    assert "rad/s" in xl and "[m]" in yl and title == "response: duffing"
    assert legend == ["stable", "unstable", "LP fold"]
    b = cb.backbone(cb.VacuumString(velocity=0.5), (0, 0.01))
    save_plot(b, tmp_path / "b.svg")
    xl, yl, title, _ = _labels(seen[-1])
    assert xl == quantities.label("F", {"model": "string"}) and "A/L" in yl
    assert title == "backbone: string, V = 0.5"
    # a loaded table plots the same, and a sweep is labelled with its parameter
    sw = cb.parameter_continuation(cb.VacuumString(), "velocity", (0, 0.2), amplitude=0.002)
    cb.write(tmp_path / "sw.h5", sw)
    save_plot(cb.load(tmp_path / "sw.h5")["velocity_at_amplitude"], tmp_path / "sw.pdf",
              x="lam", y="F")
    xl, _, title, _ = _labels(seen[-1])
    assert xl == r"$V = v/c$" and "V =" not in title
