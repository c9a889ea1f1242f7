"""Paper values, the tolerance policy, and the report rows that compare with them.

Every number a paper states is declared once, in its scenario's ``PAPER`` dict, as a
:class:`PaperValue` (a number), a :class:`PaperRange` (a bracket the paper gives) or a
:class:`PaperClaim` (a qualitative statement: "flat bottom fastest"), each with its
source in the seed (figure, table, equation or section).

The tolerance policy (one rule for every scenario):

* a number is *reproduced* when ours lies within the paper's stated uncertainty;
* where the paper states none, within a tolerance written next to the value, with
  its reason (e.g. 2x the measured seed-to-seed spread at that level, or a physical
  bound);
* no band may be wider than +-25 % of the value without a written reason
  (``wide_reason``), which the report row shows.

The rules are checked when a value is declared, so a scenario cannot import with a
tolerance that breaks them.  Verdicts are one of :data:`VERDICTS`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
NO_PAPER_VALUE = "no paper value"
NOT_RESOLVED = "not resolved at this level"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, NO_PAPER_VALUE, NOT_RESOLVED)

#: widest relative band accepted without a written ``wide_reason``
MAX_PLAIN_RELATIVE_TOLERANCE = 0.25

#: keys of every report row (``analysis.report`` and ``summary.json``)
ROW_KEYS = ("quantity", "paper", "ours", "difference", "tolerance", "verdict")


def finite_number(x):
    """float(x) if x is a finite real number, else None."""
    if x is None or isinstance(x, (bool, str)):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class PaperValue:
    """A number stated by a paper and the band within which ours reproduces it.

    value : the paper's number [unit].
    unit : its unit ("1" for dimensionless).
    source : where the seed states it ("seed 000, Sec. 3, Fig. 4").
    uncertainty : the paper's own +- [unit], when it gives one (then no reason is needed).
    tolerance : absolute half-width [unit] when the paper gives no uncertainty.
    tolerance_rel : relative half-width [1] when the paper gives no uncertainty.
    reason : why that tolerance (required with ``tolerance`` / ``tolerance_rel``).
    wide_reason : required when the band is wider than +-25 % of the value.
    """

    value: float
    unit: str
    source: str
    uncertainty: float | None = None
    tolerance: float | None = None
    tolerance_rel: float | None = None
    reason: str = ""
    wide_reason: str = ""

    def __post_init__(self):
        given = [x for x in (self.uncertainty, self.tolerance, self.tolerance_rel) if x is not None]
        if len(given) != 1:
            raise ValueError(f"PaperValue {self.value} {self.unit} ({self.source}): give exactly one of "
                             "uncertainty, tolerance, tolerance_rel")
        if not (given[0] >= 0 and math.isfinite(given[0])):
            raise ValueError(f"PaperValue {self.value} ({self.source}): tolerance must be finite and >= 0")
        if not self.source:
            raise ValueError(f"PaperValue {self.value}: source is required (figure, table or equation)")
        if self.uncertainty is None and not self.reason:
            raise ValueError(f"PaperValue {self.value} {self.unit} ({self.source}): the paper states no "
                             "uncertainty, so the tolerance needs a written reason")
        if self.relative_band > MAX_PLAIN_RELATIVE_TOLERANCE and not self.wide_reason:
            raise ValueError(f"PaperValue {self.value} {self.unit} ({self.source}): band "
                             f"+-{100 * self.relative_band:.0f} % is wider than "
                             f"+-{100 * MAX_PLAIN_RELATIVE_TOLERANCE:.0f} % without a wide_reason")

    @property
    def band(self) -> float:
        """Absolute half-width of the band [unit]."""
        if self.uncertainty is not None:
            return float(self.uncertainty)
        if self.tolerance is not None:
            return float(self.tolerance)
        return float(self.tolerance_rel) * abs(self.value)

    @property
    def relative_band(self) -> float:
        return self.band / abs(self.value) if self.value else math.inf

    def tolerance_text(self) -> str:
        if self.uncertainty is not None:
            text = f"±{self.uncertainty:g} {self.unit} (paper's uncertainty)"
        elif self.tolerance is not None:
            text = f"±{self.tolerance:g} {self.unit} ({self.reason})"
        else:
            text = f"±{100 * self.tolerance_rel:g} % ({self.reason})"
        if self.wide_reason:
            text += f"; wider than ±25 %: {self.wide_reason}"
        return text.replace(" 1 (", " (")

    def paper_text(self) -> str:
        unit = "" if self.unit == "1" else f" {self.unit}"
        unc = f" ± {self.uncertainty:g}" if self.uncertainty is not None else ""
        return f"{self.value:g}{unc}{unit} ({self.source})"

    def verdict(self, ours) -> str:
        v = finite_number(ours)
        if v is None:
            return NOT_REPRODUCED
        return REPRODUCED if abs(v - self.value) <= self.band * (1 + 1e-12) else NOT_REPRODUCED


@dataclass(frozen=True)
class PaperRange:
    """A bracket the paper gives (lo <= x <= hi) [unit]; reproduced when ours is inside."""

    lo: float
    hi: float
    unit: str
    source: str
    reason: str = ""

    def __post_init__(self):
        if not (self.lo <= self.hi):
            raise ValueError(f"PaperRange ({self.source}): lo {self.lo} must not exceed hi {self.hi}")
        if not self.source:
            raise ValueError("PaperRange: source is required")

    def tolerance_text(self) -> str:
        return f"inside [{self.lo:g}, {self.hi:g}]" + (f" ({self.reason})" if self.reason else "")

    def paper_text(self) -> str:
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{self.lo:g}–{self.hi:g}{unit} ({self.source})"

    def verdict(self, ours) -> str:
        v = finite_number(ours)
        if v is None:
            return NOT_REPRODUCED
        return REPRODUCED if self.lo <= v <= self.hi else NOT_REPRODUCED


@dataclass(frozen=True)
class PaperClaim:
    """A qualitative statement of the paper; the test that decides it is written in the
    scenario's ``summarize`` and described in ``criterion``."""

    text: str
    source: str
    criterion: str

    def __post_init__(self):
        if not (self.text and self.source and self.criterion):
            raise ValueError("PaperClaim: text, source and criterion are required")

    def tolerance_text(self) -> str:
        return self.criterion

    def paper_text(self) -> str:
        return f"{self.text} ({self.source})"

    def verdict(self, holds) -> str:
        if holds is None:
            return NOT_REPRODUCED
        return REPRODUCED if bool(holds) else NOT_REPRODUCED


def check_paper_table(paper: dict, where: str) -> dict:
    """Refuse a ``PAPER`` dict whose entries are not paper values (the policy above is
    enforced when each entry is built)."""
    if not isinstance(paper, dict):
        raise ValueError(f"{where}: PAPER must be a dict of paper values")
    for k, v in paper.items():
        if not isinstance(v, (PaperValue, PaperRange, PaperClaim)):
            raise ValueError(f"{where}: PAPER[{k!r}] is a {type(v).__name__}, not a PaperValue, "
                             "PaperRange or PaperClaim")
    return paper


def _round(x, digits=4):
    v = finite_number(x)
    if v is None:
        return x
    return float(f"{v:.{digits}g}")


def row(quantity: str, paper, ours, *, headline: str = "", ours_text: str | None = None,
        holds=None, resolved: bool = True, not_resolved_why: str = "", note: str = "") -> dict:
    """One report row comparing ``ours`` with a paper entry (or with nothing).

    Parameters
    ----------
    quantity : what is compared (with its unit in brackets).
    paper : a :class:`PaperValue`, :class:`PaperRange`, :class:`PaperClaim` or None
        (no paper value: the row shows ours only).
    ours : our number (for values and ranges) or the text shown (for claims).
    headline : a stable key naming the headline (the report's grid uses it).
    ours_text : what to show instead of the bare number (e.g. with its standard error).
    holds : for a claim, whether it holds in our runs (True/False/None = not decided).
    resolved : False when this level's model cannot contain the mechanism; the verdict
        is then "not resolved at this level" and ``not_resolved_why`` says why.
    note : anything the reader needs to read the row (which reading, which runs).
    """
    if not resolved and not not_resolved_why:
        raise ValueError(f"row {quantity!r}: resolved=False needs not_resolved_why")
    shown = ours_text if ours_text is not None else _round(ours)
    out = dict(quantity=quantity, headline=headline, ours=shown, note=note)
    if paper is None:
        out.update(paper="—", difference=None, tolerance=None, verdict=NO_PAPER_VALUE, source="")
    else:
        if isinstance(paper, PaperClaim):
            measured = paper.verdict(holds)
            diff = None
        else:
            measured = paper.verdict(ours)
            v = finite_number(ours)
            if isinstance(paper, PaperValue):
                diff = None if v is None else _round(v - paper.value)
            else:
                diff = None if v is None else _round(0.0 if paper.lo <= v <= paper.hi else
                                                     (v - paper.lo if v < paper.lo else v - paper.hi))
        out.update(paper=paper.paper_text(), difference=diff, tolerance=paper.tolerance_text(),
                   verdict=measured, source=paper.source)
    if not resolved:
        out["verdict_if_resolved"] = out["verdict"]
        out["verdict"] = NOT_RESOLVED
        out["not_resolved_why"] = not_resolved_why
    return out


def check_rows(rows, where: str) -> list:
    """Refuse report rows that lack a key or carry an unknown verdict."""
    if not isinstance(rows, list):
        raise ValueError(f"{where}: 'report' must be a list of rows")
    for i, r in enumerate(rows):
        missing = [k for k in ROW_KEYS if k not in r]
        if missing:
            raise ValueError(f"{where}: report row {i} lacks {missing}")
        if r["verdict"] not in VERDICTS:
            raise ValueError(f"{where}: report row {i} has verdict {r['verdict']!r}; one of {list(VERDICTS)}")
    return rows
