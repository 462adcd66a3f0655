"""Checks, verdicts and bootstrap intervals: the arithmetic every claim of the report shares.

A claim is decided by a list of `Check`s. Each check is an estimate with (when there are enough
tasks) a percentile-bootstrap interval (g2p.analysis: crossed over learners × tasks where every
learner ran the same tasks, else one level over units), compared against a threshold from conf/report. The rule
is deliberately conservative, so "holds" means the data leave no doubt at the chosen level:

    pass        the estimate and the whole interval are on the claimed side of the threshold
    point only  the estimate is, the interval is not (or there are too few tasks for one, or
                diverged runs were left out of the estimate)
    fail        the estimate is not
    n/a         the check has no data (its reason is in the note)

A claim holds when every check passes, does not hold when every check fails, and holds partly
otherwise; a claim none of whose checks has data is "not evaluated".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from g2p.analysis.bootstrap import MIN_BOOT, Interval

PASS, POINT, FAIL, NA = "pass", "point only", "fail", "n/a"
HOLDS, PARTLY, NOT_HOLD, NOT_EVALUATED = "holds", "partly", "does not hold", "not evaluated"
VERDICTS = (HOLDS, PARTLY, NOT_HOLD, NOT_EVALUATED)
OPS = ("<", "<=", ">", ">=", "in")
MARKS = {PASS: "✓", POINT: "≈", FAIL: "✗", NA: "–"}
SYMBOLS = {"<": "<", "<=": "≤", ">": ">", ">=": "≥"}


def _holds(x: float, op: str, bound: float | Interval) -> bool:
    if op == "in":
        lo, hi = bound  # type: ignore[misc]
        return lo <= x <= hi
    b = float(bound)  # type: ignore[arg-type]
    return {"<": x < b, "<=": x <= b, ">": x > b, ">=": x >= b}[op]


@dataclass(frozen=True)
class Check:
    """One tested statement: `estimate op bound`, e.g. mean(OL - CL) > 0 rad."""

    label: str
    estimate: float
    op: str
    bound: float | Interval
    ci: Interval | None = None
    units: str = "rad"
    diverged: int = 0
    note: str = ""
    # False where no interval exists by design (one trial, a location on a sweep); otherwise a
    # missing interval (too few tasks) keeps the check from passing outright.
    ci_expected: bool = True

    def __post_init__(self) -> None:
        if self.op not in OPS:
            raise ValueError(f"check {self.label!r}: op {self.op!r} is unknown; allowed: {list(OPS)}")

    @property
    def status(self) -> str:
        if self.estimate is None or not math.isfinite(self.estimate):
            return NA
        if not _holds(self.estimate, self.op, self.bound):
            return FAIL
        if self.diverged:
            return POINT  # the mean leaves the diverged runs out, so it cannot settle the check
        if self.ci is None:
            return POINT if self.ci_expected else PASS
        if not all(_holds(v, self.op, self.bound) for v in self.ci):
            return POINT
        return PASS

    def text(self, fmt: str = ".3g") -> str:
        """One line: mark, label, estimate [CI], the threshold, and notes."""
        if self.status == NA:
            return f"{MARKS[NA]} {self.label}: no data ({self.note or 'nothing to compare'})"
        est = format_value(self.estimate, self.ci, self.units, fmt)
        if self.op == "in":
            lo, hi = self.bound  # type: ignore[misc]
            want = f"in [{lo:{fmt}}, {hi:{fmt}}]"
        else:
            want = f"{SYMBOLS[self.op]} {float(self.bound):{fmt}}"  # type: ignore[arg-type]
        extra = []
        if self.ci is None and self.ci_expected:
            extra.append(f"fewer than {MIN_BOOT} tasks (or maps): no interval")
        if self.diverged:
            extra.append(f"{self.diverged} diverged run{'s' if self.diverged != 1 else ''} counted, not averaged")
        if self.note:
            extra.append(self.note)
        tail = f" ({'; '.join(extra)})" if extra else ""
        return f"{MARKS[self.status]} {self.label}: {est}, wanted {want}{tail}"


def verdict(checks: Sequence[Check]) -> str:
    """holds / partly / does not hold / not evaluated, from the checks' statuses."""
    statuses = [c.status for c in checks]
    if not statuses or all(s == NA for s in statuses):
        return NOT_EVALUATED
    if all(s == PASS for s in statuses):
        return HOLDS
    if all(s == FAIL for s in statuses):
        return NOT_HOLD
    return PARTLY


def tally(checks: Sequence[Check]) -> str:
    """The checks' statuses counted, in the order ✓ ≈ ✗ –: "2 ✓, 1 ✗, 1 –" (what a verdict rests on)."""
    counts = [(sum(c.status == s for c in checks), MARKS[s]) for s in (PASS, POINT, FAIL, NA)]
    return ", ".join(f"{n} {m}" for n, m in counts if n)


def format_value(x: float, ci: Interval | None, units: str = "", fmt: str = ".3g") -> str:
    """'0.0812 [0.0751, 0.0874] rad' (or without the interval)."""
    if x is None or not math.isfinite(x):
        return "n/a"
    body = f"{x:{fmt}}"
    if ci is not None and all(math.isfinite(v) for v in ci):
        body += f" [{ci[0]:{fmt}}, {ci[1]:{fmt}}]"
    return f"{body} {units}".strip()


@dataclass(frozen=True)
class Bootstrap:
    """The report's bootstrap: `n_boot` resamples at confidence `level` (g2p.analysis.bootstrap)."""

    n_boot: int
    level: float
