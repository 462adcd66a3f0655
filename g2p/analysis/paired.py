"""Runs of one input as (learner, trial) units, and the one pairing of two inputs.

A run is identified by its key columns; within one input (controller, condition, map,
refinement) a unit is (learner, trial). A metrics table without a `learner` column is one
learner (learner 0). Two inputs are paired unit by unit, never by row order; a unit that
diverged or is missing under either input is dropped and counted (diverged runs are counted,
never averaged).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.artifacts import schema as S

LEARNER = getattr(S, "LEARNER", "learner")


def select(table: pa.Table, **match: Any) -> pa.Table:
    """Rows whose columns equal the given values (e.g. controller="open", condition="")."""
    mask = None
    for col, v in match.items():
        if v is None:
            continue
        if col == LEARNER and col not in table.column_names:
            m = pa.array(np.full(table.num_rows, int(v) == 0))
        else:
            m = pc.equal(table[col], pa.scalar(v, table.schema.field(col).type))
        mask = m if mask is None else pc.and_(mask, m)
    return table if mask is None else table.filter(mask)


def learners_of(table: pa.Table) -> np.ndarray:
    """The learner of every row (0 for a table without the column)."""
    if LEARNER in table.column_names:
        return np.asarray(table[LEARNER].to_numpy(zero_copy_only=False), dtype=int)
    return np.zeros(table.num_rows, dtype=int)


@dataclass(frozen=True)
class Values:
    """One input's runs, sorted by (learner, trial): the value, and which runs diverged (NaN)."""

    learners: np.ndarray
    trials: np.ndarray
    values: np.ndarray
    diverged: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return ~self.diverged & np.isfinite(self.values)

    @property
    def n_diverged(self) -> int:
        return int(self.diverged.sum())

    @property
    def n_learners(self) -> int:
        return int(np.unique(self.learners).size)

    def keep(self, mask: np.ndarray) -> Values:
        mask = np.asarray(mask, dtype=bool)
        return Values(self.learners[mask], self.trials[mask], self.values[mask], self.diverged[mask])

    def finite(self) -> Values:
        """The runs that finished (diverged ones left out)."""
        return self.keep(self.ok)


def values(table: pa.Table, column: str = S.ERROR, **match: Any) -> Values:
    """Per-unit `column` of the runs matching `match`; one run per (learner, trial) or ValueError."""
    rows = select(table, **match)
    learners = learners_of(rows)
    trials = np.asarray(rows[S.TRIAL].to_numpy(), dtype=int)
    keys = set(zip(learners.tolist(), trials.tolist()))
    if len(keys) != trials.size:
        raise ValueError(f"metrics rows matching {match} hold some (learner, trial) more than once; narrow the "
                         f"selection (condition, map, refinement)")
    order = np.lexsort((trials, learners))
    v = np.asarray(rows[column].to_numpy(zero_copy_only=False), dtype=float)[order]
    div = np.asarray(rows[S.DIVERGED].to_numpy(zero_copy_only=False), dtype=bool)[order]
    return Values(learners[order], trials[order], v, div)


@dataclass(frozen=True)
class Paired:
    """Two inputs' values on the units both ran without diverging, in (learner, trial) order."""

    learners: np.ndarray
    trials: np.ndarray
    a: np.ndarray
    b: np.ndarray
    dropped: tuple[tuple[int, int, str], ...]  # (learner, trial, why) of every unit left out
    n_diverged: int    # runs (of either input) that diverged
    n_missing: int     # units run by one input only (or, when expected, by neither)

    @property
    def n(self) -> int:
        return int(self.trials.size)

    @property
    def n_dropped(self) -> int:
        return len(self.dropped)

    def dropped_text(self) -> str:
        units = set(zip(self.learners.tolist(), self.trials.tolist())) | {(m, t) for m, t, _ in self.dropped}
        crossed = len(units) > len({t for _, t in units})  # some task ran under several learners
        return "; ".join((f"learner {m}, trial {t}" if crossed else f"trial {t}") + f": {why}"
                         for m, t, why in self.dropped)


def pair(a: Values, b: Values, names: tuple[str, str] = ("A", "B"),
         expected: Iterable[tuple[int, int]] = ()) -> Paired:
    """Match two inputs unit by unit; a unit diverged or missing under either is dropped with the reason.

    `expected` lists (learner, trial) units that should exist (e.g. every task), so a unit absent
    from both inputs is counted too.
    """
    ia = {k: i for i, k in enumerate(zip(a.learners.tolist(), a.trials.tolist()))}
    ib = {k: i for i, k in enumerate(zip(b.learners.tolist(), b.trials.tolist()))}
    keep, dropped = [], []
    n_div = n_missing = 0
    for key in sorted(set(ia) | set(ib) | set(expected)):
        why = []
        for name, idx, v in ((names[0], ia, a), (names[1], ib, b)):
            if key not in idx:
                why.append(f"missing in {name}")
            elif v.diverged[idx[key]] or not math.isfinite(v.values[idx[key]]):
                why.append(f"diverged in {name}")
        n_div += sum(w.startswith("diverged") for w in why)
        n_missing += any(w.startswith("missing") for w in why)
        if why:
            dropped.append((key[0], key[1], ", ".join(why)))
        else:
            keep.append(key)
    arr = np.asarray(keep, dtype=int).reshape(-1, 2)
    return Paired(arr[:, 0], arr[:, 1], np.asarray([a.values[ia[k]] for k in keep], dtype=float),
                  np.asarray([b.values[ib[k]] for k in keep], dtype=float), tuple(dropped), n_div, n_missing)
