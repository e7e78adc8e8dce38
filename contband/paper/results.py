"""What a reproduction step returns: values beside the paper's, tables, figures, branches."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Value:
    """One reproduced number.

    Attributes
    ----------
    value
        Our value (``None`` when no value exists, e.g. no periodic solution there).
    settings
        Resolution it was computed at: string elements, fluid level, harmonics, ...
    note
        One line: why it differs from the paper, or why it does not exist.
    text
        The value as it should be printed when it is not a plain number (e.g. "4-12").
    """

    value: float | None
    settings: str = ""
    note: str = ""
    text: str = ""

    def shown(self, digits: int = 4) -> str:
        """The value as text (``text`` if given, else the number to ``digits`` digits)."""
        if self.text:
            return self.text
        if self.value is None:
            return "none"
        return f"{self.value:.{digits}g}"


@dataclass
class Section:
    """The results of one part of the reproduction (a figure, a table, a study).

    Attributes
    ----------
    name
        Short name, also the prefix of its branches in the archive.
    title
        Heading in the report.
    values
        Reproduced numbers keyed like :attr:`contband.paper.quotes.Quote.key`.
    tables
        Markdown tables (already formatted) shown under the heading.
    figures
        PNG file names (relative to the output directory) with a caption each.
    branches
        Branches to archive.
    text
        Paragraphs of explanation.
    data
        Arrays for the figures (e.g. the error curves of Figs. 4-5).
    seconds
        Wall time of the section.
    warnings
        What the library warned about while the section ran, grouped: ``(count,
        example text)`` (filled in by :func:`contband.paper.reproduce.reproduce`).
    """

    name: str
    title: str
    values: dict[str, Value] = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    branches: list[Any] = field(default_factory=list)
    text: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    warnings: list[tuple[int, str]] = field(default_factory=list)


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    """A Markdown table; floats are printed with 4 significant digits."""
    def cell(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)
