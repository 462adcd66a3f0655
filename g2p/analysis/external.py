"""The paper's statistics on per-trial errors from a file: `g2p compare FILE`.

Checks the published p-values (or any other study's) with the tests the statistics stage runs
on this pipeline's own runs (`g2p.analysis.stats.compare_paired`: scipy's f_oneway, the Wilcoxon
signed-rank and the paired t test, with effect sizes and a bootstrap interval of the mean
difference). FILE is a CSV or Parquet table with one row per task and input: `trial` (the task,
an integer), `controller` and `map` (the input, as conf/stats names them: open/closed,
ol_map/cl_map) and `error` (rad), e.g. the 50 last-refinement errors of each row of experiment
10. Every configured pair (`stats.pairs`) is compared on the trials both of its inputs have.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.analysis.stats import OK, bootstrap_rng, compare_paired
from g2p.analysis.stats_settings import ANOVA, load_settings
from g2p.artifacts import schema as S
from g2p.config import ConfigError

COLUMNS = {"trial": pa.int64(), "controller": pa.string(), "map": pa.string(), "error": pa.float64()}
REFINEMENT = 0  # the bootstrap stream's refinement key for outside data (the study's refinements are 1..R)


def read_errors(path: str | Path) -> pa.Table:
    """FILE's four columns, checked: present, of their type, finite errors, one row per (trial, input)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file; allowed: a .csv or .parquet table of per-trial errors")
    if path.suffix.lower() == ".csv":
        from pyarrow import csv

        try:
            table = csv.read_csv(path)
        except pa.ArrowInvalid as exc:
            raise ConfigError(f"{path}: not a readable CSV table: {exc}") from None
    elif path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
    else:
        raise ConfigError(f"{path}: suffix {path.suffix!r}; allowed: .csv or .parquet")
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise ConfigError(f"{path}: columns {missing} are missing (has {table.column_names}); allowed: a table with "
                          f"columns {list(COLUMNS)}")
    out = {}
    for c, typ in COLUMNS.items():
        try:
            out[c] = pc.cast(table[c], typ)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
            raise ConfigError(f"{path}: column {c!r} is {table[c].type}, not {typ}") from None
        if out[c].null_count:  # (the CSV reader reads nan and NaN as empty)
            first = int(np.flatnonzero(pc.is_null(out[c]).to_numpy(zero_copy_only=False))[0])
            raise ConfigError(f"{path}: column {c!r} is empty or NaN at row {first} ({out[c].null_count} such rows); "
                              "allowed: a value in every row (leave out a run that diverged)")
    t = pa.table(out)
    err = t["error"].to_numpy()
    bad = np.flatnonzero(~np.isfinite(err))
    if bad.size:
        raise ConfigError(f"{path}: error is {err[bad[0]]} at row {int(bad[0])}; allowed: finite errors in rad "
                          "(leave out a run that diverged)")
    keys = list(zip(*(t[c].to_pylist() for c in ("trial", "controller", "map"))))
    seen: set = set()
    for i, k in enumerate(keys):
        if k in seen:
            raise ConfigError(f"{path}: row {i} repeats (trial, controller, map) {k}; allowed: one error per task and input")
        seen.add(k)
    return t


def compare_file(path: str | Path, cfg: Mapping[str, Any]) -> pa.Table:
    """STATS_SCHEMA rows: every configured pair compared on FILE's errors (see the module doc)."""
    settings = load_settings(cfg)
    t = read_errors(path)
    err = {(tr, c, m): e for tr, c, m, e in zip(*(t[k].to_pylist() for k in COLUMNS))}
    inputs = sorted({(c, m) for _, c, m in err})
    rows = []
    for i, pair in enumerate(settings.pairs):
        need = [(a.controller, a.map) for a in (pair.a, pair.b)]
        absent = [x for x in need if x not in inputs]
        if absent:
            raise ConfigError(f"{path}: pair {pair.id!r} needs inputs {absent} (controller, map), which the file does not "
                              f"have; it has {inputs}")
        trials = sorted({tr for tr, c, m in err if (c, m) == need[0]} & {tr for tr, c, m in err if (c, m) == need[1]})
        if not trials:
            raise ConfigError(f"{path}: pair {pair.id!r}: no trial has an error under both {need[0]} and {need[1]}")
        a = np.array([err[(tr, *need[0])] for tr in trials])
        b = np.array([err[(tr, *need[1])] for tr in trials])
        only = len({tr for tr, c, m in err if (c, m) in need}) - len(trials)
        rows += compare_paired(a, b, pair.a, pair.b, settings, bootstrap_rng(settings, i, REFINEMENT), pair_id=pair.id,
                               refinement=REFINEMENT, last_refinement=True, n_dropped=only,
                               dropped=f"{only} trial(s) with only one of the two inputs" if only else "")
    return pa.Table.from_pylist(rows, schema=S.STATS_SCHEMA)


def format_comparison(table: pa.Table, cfg: Mapping[str, Any]) -> str:
    """A plain-text table of `compare_file`'s rows, the published ANOVA p-value beside the ANOVA."""
    settings = load_settings(cfg)
    published = {p.id: p.published_anova_p for p in settings.pairs}
    level = f"{100 * settings.ci_level:g} %"
    lines = [f"{'pair':<34} {'n':>3} {'mean A':>8} {'mean B':>8} {'A - B [' + level + ' interval]':>28} {'test':<20} "
             f"{'statistic':>10} {'p':>11} {'published p':>11}  effect size"]
    for r in table.to_pylist():
        pub = published.get(r[S.PAIR_ID]) if r[S.TEST] == ANOVA else None
        note = "" if r[S.OUTCOME] == OK else f"  ({r[S.OUTCOME]})"
        diff = f"{r[S.MEAN_DIFFERENCE]:+.4f} [{r[S.CI_LOW]:+.4f}, {r[S.CI_HIGH]:+.4f}]"
        lines.append(f"{r[S.PAIR_ID]:<34} {r[S.N_PAIRS]:>3} {r[S.MEAN_A]:>8.4f} {r[S.MEAN_B]:>8.4f} {diff:>28} {r[S.TEST]:<20} "
                     f"{r[S.STATISTIC]:>10.4g} {r[S.P_VALUE]:>11.4e} {'' if pub is None else f'{pub:.4e}':>11}  "
                     f"{r[S.EFFECT_SIZE_NAME]} {r[S.EFFECT_SIZE]:.3g}{note}")
    return "\n".join(lines)
