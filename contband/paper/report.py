"""``report.md``: every number [KL09] quotes beside ours, then each section's evidence.

The first table walks :data:`contband.paper.quotes.QUOTES` in the paper's order: the
paper's value, ours (from the sections' :class:`~contband.paper.results.Value`), the
difference, what ours was computed with (string elements, fluid mesh and level, H) and a
one-line explanation. A quote no section has reproduced yet (a section failed, or was
not run) says so in its row instead of disappearing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from contband.paper.quotes import QUOTES
from contband.paper.results import Section, Value


def difference(paper: float | None, ours: Value | None, unit: str = "-") -> str:
    """``ours - paper`` relative to the paper, in percent.

    Absolute when the paper's value is 0; a ratio for times (they differ by orders of
    magnitude).
    """
    if paper is None or ours is None or ours.value is None:
        return "-"
    v = float(ours.value)
    if not math.isfinite(v):
        return "-"
    if unit in ("s", "ratio") and paper > 0:
        return f"x {v / paper:.2g}"
    if paper == 0:
        return f"{v - paper:+.3g}"
    return f"{100.0 * (v - paper) / abs(paper):+.3g} %"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def quote_table(sections: Sequence[Section], missing: dict[str, str]) -> str:
    """The table of quoted numbers; ``missing[key]`` says why a value is absent.

    Where the ``loading`` section ran, a column gives each air number at the
    paper-calibrated air loading (its values ``calibrated:<key>``) beside ours, which
    stays at the physical air density.
    """
    values: dict[str, Value] = {}
    for sec in sections:
        values.update(sec.values)
    cal = {k.split(":", 1)[1]: v for k, v in values.items() if k.startswith("calibrated:")}
    rho = values.get("loading_density")
    head = ["where", "quantity", "[KL09]", "contband", "difference"]
    if cal:
        head.append(f"at the paper-calibrated loading ({rho.shown() if rho else '?'})")
    head += ["computed with", "explanation"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for q in QUOTES:
        ours = values.get(q.key)
        paper = "-" if q.value is None else f"{q.value:g}"
        if q.unit not in ("-", "", "ratio"):
            paper += f" {q.unit}"
        if q.conditions:
            paper += f" ({q.conditions})"
        extra = []
        if cal:
            c = cal.get(q.key)
            extra = [f"{c.shown()} ({difference(q.value, c, q.unit)})" if c else "-"]
        if ours is None:
            why = missing.get(q.key, "not computed in this run")
            row = [q.where, q.quantity, paper, "not computed", "-", *extra, "-", why]
        else:
            shown = ours.shown()
            if ours.value is not None and q.unit not in ("-", "", "%", "ratio"):
                shown += f" {q.unit}"
            elif q.unit == "%" and ours.value is not None:
                shown += " %"
            row = [q.where, q.quantity, paper, shown, difference(q.value, ours, q.unit),
                   *extra, ours.settings, ours.note]
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines)


def section_text(sec: Section) -> str:
    """One section: heading, paragraphs, tables, figures, its values not in the quotes."""
    out = [f"## {sec.title}", "", f"*{sec.seconds:.1f} s.*", ""]
    for para in sec.text:
        out += [para, ""]
    quoted = {q.key for q in QUOTES}
    extra = [(k, v) for k, v in sec.values.items()
             if k not in quoted and not k.startswith("calibrated:")]
    if extra:
        out += ["| value | contband | computed with | note |", "|---|---|---|---|"]
        out += ["| " + " | ".join(_cell(c) for c in (k, v.shown(), v.settings, v.note)) + " |"
                for k, v in extra]
        out.append("")
    for table in sec.tables:
        out += [table, ""]
    for name, caption in sec.figures:
        out += [f"![{caption}]({name})", "", f"*{caption}* (`{name}`)", ""]
    if sec.warnings:
        total = sum(n for n, _ in sec.warnings)
        out += [f"Warnings of the library during this section ({total}; the points they "
                f"concern carry their flags in the archive):", ""]
        out += [f"- {n} x {_cell(text)}" for n, text in sec.warnings]
        out.append("")
    return "\n".join(out)


def render(sections: Sequence[Section], *, header: dict[str, str],
           failures: dict[str, str]) -> str:
    """The whole report.

    ``header``: run facts (mode, time, machine, command); ``failures``: section name ->
    one line why it did not finish.
    """
    missing = {}
    lines = ["# Reproduction of Koivurova & Laukkanen, J. Sound Vib. 324 (2009) 903-915", ""]
    lines += [f"- **{k}**: {v}" for k, v in header.items()]
    lines.append("")
    if failures:
        lines += ["**Sections that did not finish:**", ""]
        lines += [f"- `{name}`: {why}" for name, why in failures.items()]
        lines.append("")
        missing = {q.key: "its section did not finish" for q in QUOTES}
    summary = [sec.data["summary"] for sec in sections if "summary" in sec.data]
    if summary:  # the report's central question, answered above the evidence
        lines += ["## The air loading", "", *summary, ""]
    lines += ["## Every number the paper quotes", "",
              "Differences are ours minus the paper's, relative to the paper's value. "
              "*computed with* gives the resolution of our value: string elements, fluid "
              "mesh layout and level, harmonics H. The sections below hold the evidence "
              "(convergence, tables, figures).", "",
              quote_table(sections, missing), ""]
    for sec in sections:
        lines += [section_text(sec), ""]
    return "\n".join(lines).rstrip() + "\n"
