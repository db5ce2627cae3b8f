"""The reproduction report: the verdict on each of the paper's claims first, then one row
per quantity with the paper's value beside ours.

A :class:`Claim` carries the number its verdict is computed from, the bound the paper
states or implies, and a tolerance in the same unit; :func:`judge` is the only rule:

- the measured number is on the claimed side of the bound by more than the tolerance:
  **holds**;
- on the other side by more than the tolerance: **does not hold**;
- closer to the bound than the tolerance: **within noise** (neither shown nor refuted).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
WITHIN_NOISE = "within noise"
#: ``Claim.sense``: the claim is ``measured <= bound`` or ``measured >= bound``.
AT_MOST, AT_LEAST = "<=", ">="


def judge(measured: float, sense: str, bound: float, tolerance: float) -> str:
    """Verdict of the claim ``measured <sense> bound`` with a noise band ``tolerance``
    (module docstring); a NaN measurement is an error, not a verdict."""
    if sense not in (AT_MOST, AT_LEAST):
        raise ValueError(f"sense = {sense!r}: expected {AT_MOST!r} or {AT_LEAST!r}")
    if not math.isfinite(measured) or tolerance < 0:
        raise ValueError(f"measured = {measured!r}, tolerance = {tolerance!r}: expected a "
                         "finite measurement and a tolerance >= 0")  # fmt: skip
    margin = bound - measured if sense == AT_MOST else measured - bound
    if abs(margin) <= tolerance:
        return WITHIN_NOISE
    return HOLDS if margin > 0 else DOES_NOT_HOLD


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or, with ``group = "beyond"``, one goal of the design beyond
    it) and the measurement that decides it.

    Parameters
    ----------
    claim : str
        The claim in a sentence.
    where : str
        Where it is made (section, figure, table, equation of the paper).
    quantity : str
        What ``measured`` is, with its unit (e.g. ``"max R_a over the four runs"``).
    measured : float
        The number the verdict is computed from.
    sense, bound, tolerance : str, float, float
        The claim is ``measured <= bound`` (``sense = "<="``) or ``>=``, decided outside a
        band of ``tolerance`` (same unit as ``measured``) around ``bound``.
    why : str
        What the number means and why the verdict is what it is.
    group : str
        ``"paper"`` (the verdict table) or ``"beyond"`` (the beyond-the-paper summary).
    """

    claim: str
    where: str
    quantity: str
    measured: float
    sense: str
    bound: float
    tolerance: float
    why: str = ""
    group: str = "paper"

    @property
    def verdict(self) -> str:
        """:func:`judge` of this claim."""
        return judge(self.measured, self.sense, self.bound, self.tolerance)

    def criterion(self) -> str:
        """The rule as printed: ``"≤ 1 (noise ±0.02)"``."""
        sign = "≤" if self.sense == AT_MOST else "≥"
        return f"{sign} {fmt_number(self.bound, 6)} (noise ±{fmt_number(self.tolerance, 6)})"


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


#: Columns of the verdict tables.
VERDICT_COLUMNS = ("#", "claim", "where", "measured", "criterion", "verdict", "why")


def _verdict_table(claims: list[Claim]) -> list[str]:
    lines = ["| " + " | ".join(VERDICT_COLUMNS) + " |", "|" + "---|" * len(VERDICT_COLUMNS)]
    for i, c in enumerate(claims, 1):
        cells = (str(i), c.claim, c.where, f"{fmt_number(c.measured)} ({c.quantity})",
                 c.criterion(), f"**{c.verdict}**", c.why)  # fmt: skip
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return lines


def _verdict_counts(claims: list[Claim]) -> str:
    counts = {v: sum(c.verdict == v for c in claims) for v in (HOLDS, DOES_NOT_HOLD, WITHIN_NOISE)}
    return ", ".join(f"{n} {v}" for v, n in counts.items())


def split_items(items) -> tuple[list[Row], list[Claim]]:
    """``(rows, claims)`` of a mixed list returned by the experiments."""
    rows = [x for x in items if isinstance(x, Row)]
    claims = [x for x in items if isinstance(x, Claim)]
    return rows, claims


def render_report(items: list, *, title: str, preamble: str = "", figures=()) -> str:
    """Markdown text of the report: the verdict table of the paper's claims, the
    beyond-the-paper summary (when it ran), then the rows grouped by section in first-seen
    order, then the figures."""
    rows, claims = split_items(items)
    sections: dict[str, list[Row]] = {}
    for row in rows:
        sections.setdefault(row.section, []).append(row)
    lines = [f"# {title}", ""]
    if preamble:
        lines += [preamble.strip(), ""]
    rule = ("A verdict is computed from the measured number alone: **holds** when it is on the "
            "claimed side of the criterion's bound by more than the noise, **does not hold** "
            "when on the other side by more than the noise, **within noise** when closer to "
            "the bound than that (neither shown nor refuted). The sections below the tables "
            "hold every number they are computed from.")  # fmt: skip
    paper = [c for c in claims if c.group == "paper"]
    beyond = [c for c in claims if c.group == "beyond"]
    if paper:
        lines += ["## Verdicts: the paper's claims", "", f"{_verdict_counts(paper)}. {rule}", ""]
        lines += _verdict_table(paper) + [""]
    if beyond:
        lines += ["## Beyond the paper: summary", "",
                  f"Goals of the design beyond the paper ({_verdict_counts(beyond)}); details "
                  "in the 'Beyond the paper' sections below.", ""]  # fmt: skip
        lines += _verdict_table(beyond) + [""]
    if claims and rows:
        lines += ["# Details", ""]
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


def claims_json(claims: list[Claim]) -> list[dict]:
    """The claims as plain dicts (every field, and the verdict)."""
    return [{**asdict(c), "verdict": c.verdict} for c in claims]


def write_report(path: str | Path, items: list, **kwargs) -> Path:
    """Write :func:`render_report` to ``path`` (parent directories created) and, when there
    are claims, ``verdicts.json`` beside it (:func:`claims_json`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(items, **kwargs), encoding="utf-8")
    claims = split_items(items)[1]
    if claims:
        (path.parent / "verdicts.json").write_text(
            json.dumps(claims_json(claims), indent=1, ensure_ascii=False), encoding="utf-8"
        )
    return path
