"""The reproduction report: one row per quantity, the paper's value beside ours."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Row:
    """One line of ``report.md``.

    Parameters
    ----------
    section : str
        Heading the row is listed under (e.g. ``"Synthesis"``, ``"Path following"``).
    quantity : str
        What is compared, with units.
    paper : str
        The paper's value as printed (``"—"`` where the paper gives none).
    ours : str
        Our measured value.
    note : str
        Agreement, or the explanation of a disagreement.
    """

    section: str
    quantity: str
    paper: str
    ours: str
    note: str = ""


#: Magnitudes below this print as 0 (round-off of a numerically zero quantity).
ZERO_BELOW = 1e-12


def fmt_number(x: float, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits; ``|x| < 1e-12`` prints as ``0``."""
    x = float(x)
    if abs(x) < ZERO_BELOW:
        return "0"
    return f"{x:.{digits}g}"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def render_report(rows: list[Row], *, title: str, preamble: str = "", figures=()) -> str:
    """Markdown text of the report: rows grouped by section, in first-seen order."""
    sections: dict[str, list[Row]] = {}
    for row in rows:
        sections.setdefault(row.section, []).append(row)
    lines = [f"# {title}", ""]
    if preamble:
        lines += [preamble.strip(), ""]
    for section, section_rows in sections.items():
        lines += [f"## {section}", "", "| quantity | paper | ours | note |", "|---|---|---|---|"]
        lines += [
            f"| {_cell(r.quantity)} | {_cell(r.paper)} | {_cell(r.ours)} | {_cell(r.note)} |"
            for r in section_rows
        ]
        lines.append("")
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
        lines.append("")
    return "\n".join(lines)


def write_report(path: str | Path, rows: list[Row], **kwargs) -> Path:
    """Write :func:`render_report` to ``path`` (parent directories created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(rows, **kwargs), encoding="utf-8")
    return path
