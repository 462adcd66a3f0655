"""The paper's statistics on per-trial errors from a file: `g2p compare FILE`.

Checks the published p-values (or any other study's) with the tests the statistics stage runs
on this pipeline's own runs (`g2p.analysis.stats.compare_paired`: scipy's f_oneway, the Wilcoxon
signed-rank and the paired t test, with effect sizes and a bootstrap interval of the mean
difference). FILE is a CSV or Parquet table in one of two layouts:

- long: one row per task and input, columns `trial` (the task, an integer), `controller` and
  `map` (the input, as conf/stats names them: open/closed, ol_map/cl_map) and `error` (rad);
- wide: one row per task, one column per input named `controller/map` (e.g. `closed/cl_map`),
  and a `trial` column (without one, row i is task i); an empty cell: that task lacks that input.

Errors are tracking errors, in rad unless the file is read with `unit="deg"` (`g2p compare --unit
deg`; nothing in a CSV says its unit, so the caller says it): finite, 0..2π rad (`MAX_ERROR`, 360 in
degrees); a NaN is refused, never read as a missing run. Degrees are converted to rad on reading, so the
statistics are the same either way (the tests and effect sizes do not depend on the unit); the printout
gives means and intervals in the file's unit. Names are trimmed of spaces in both layouts. Rows in messages count from 0 below the
header. Either layout may carry a `refinement` column (an integer): each refinement is then compared on its own
and the last one is flagged, as the statistics stage does; without it the file is one comparison,
e.g. the 50 last-refinement errors of each row of experiment 10. Every configured pair
(`stats.pairs`) is compared on the trials both of its inputs have.
"""

from __future__ import annotations

import json
import math
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p import streams
from g2p.analysis.bootstrap import batch_size
from g2p.analysis.stats import OK, compare_paired
from g2p.analysis.stats_settings import ANOVA, STATS_KEYS, load_settings
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import INTEGRITY_MISMATCH, READ_ERRORS, CorruptArtifactError, rebuild_command
from g2p.config import ConfigError

TRIAL, CONTROLLER, MAP, ERROR, REFINEMENT = S.TRIAL, S.CONTROLLER, S.MAP, S.ERROR, S.REFINEMENT
COLUMNS = {TRIAL: pa.int64(), CONTROLLER: pa.string(), MAP: pa.string(), ERROR: pa.float64()}
NO_REFINEMENT = 0  # a file without a refinement column: one comparison, keyed 0
LAYOUTS = (f"long: columns {list(COLUMNS)} (and optionally {REFINEMENT!r}); wide: a column per input named "
           f"'controller/map', e.g. 'closed/cl_map', and optionally {TRIAL!r} and {REFINEMENT!r}")


# The stats keys g2p compare reads, and those naming the pipeline's metrics (experiment, column),
# which it does not: FILE takes their place.
NOT_READ = ("experiment", "metric")
READ = tuple(k for k in STATS_KEYS if k not in NOT_READ)
UNUSED_KEY = "g2p.unused_inputs"  # compare_file's table: the file's inputs no pair compares, with their row counts
SKIPPED_KEY = "g2p.skipped_pairs"  # and the configured pairs it could not compare, with the inputs the file lacks
NOTES_KEY = "g2p.compare_notes"  # and what else the printout says under the table (a pair without the last refinement)
MAX_ERROR = 2 * math.pi  # rad: no joint-angle RMSE exceeds a full turn (a larger value is degrees, or not an error)
DEGREES_HINT = 1.0  # rad: a file whose every error is above it may be in degrees (said, not refused)
UNITS = {"rad": 1.0, "deg": math.pi / 180}  # rad per unit of a file's errors


def check_unit(unit: str) -> float:
    if unit not in UNITS:
        raise ConfigError(f"unit {unit!r}; allowed: {sorted(UNITS)} (the unit of the file's errors)")
    return UNITS[unit]


def _row(i: int) -> str:
    return f"row {i} (counted from 0 below the header)"


def _read(path: Path) -> pa.Table:
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory; allowed: a .csv or .parquet table of per-trial errors")
    if not path.exists():
        raise ConfigError(f"{path}: no such file; allowed: a .csv or .parquet table of per-trial errors")
    if not path.is_file():
        raise ConfigError(f"{path}: is not a regular file (a device, pipe or socket); allowed: a .csv or .parquet "
                          f"table of per-trial errors")
    if path.suffix.lower() == ".csv":
        from pyarrow import csv

        raw = path.read_bytes()
        if b"\0" in raw:
            raise ConfigError(f"{path}: holds NUL bytes: a binary file (a spreadsheet, an archive) or UTF-16 text, not "
                              f"a CSV; allowed: a UTF-8 CSV table (a spreadsheet saves one as 'CSV UTF-8')")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: byte {exc.start} is not UTF-8 ({raw[max(exc.start - 10, 0):exc.start + 10]!r}); "
                              f"allowed: a UTF-8 CSV table (save it as UTF-8, not Latin-1 or a code page)") from None
        header = text.removeprefix("\ufeff").partition("\n")[0].rstrip("\r")  # after a byte-order mark
        sep = next((name for d, name in ((";", "semicolons"), ("\t", "tabs"), ("|", "bars"))
                    if d in header and "," not in header), None)
        if sep:  # a spreadsheet's export in another locale: another separator (and decimal commas)
            raise ConfigError(f"{path}: its header {header!r} is one column with {sep} in it: the file has {sep} between "
                              f"columns; allowed: a CSV with commas between columns and points as decimal marks")
        try:
            # Only an empty cell is missing: 'nan', 'NaN' and 'inf' stay numbers (refused below as not
            # finite), so a NaN-marked run is never taken for a run that is absent.
            table = csv.read_csv(path, convert_options=csv.ConvertOptions(null_values=[""], strings_can_be_null=True))
        except pa.ArrowInvalid as exc:
            raise ConfigError(f"{path}: not a readable CSV table: {' '.join(str(exc).split())}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not UTF-8 text; allowed: a UTF-8 CSV table") from None
        if table.num_columns > 1 and table.num_rows:  # a spreadsheet's trailing empty rows (",,,,"): nothing in them
            blank = np.logical_and.reduce([c.is_null().to_numpy(zero_copy_only=False) for c in table.columns])
            filled = np.flatnonzero(~blank)
            table = table.slice(0, int(filled[-1]) + 1 if filled.size else 0)
    elif path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        try:
            names = pq.read_schema(path).names
            twice = sorted({c for c in names if names.count(c) > 1})  # pyarrow's reader would name its internals
            table = None if twice else pq.read_table(path, page_checksum_verification=True)  # checksums checked
        except READ_ERRORS as exc:  # what a damaged file raises
            raise ConfigError(f"{path}: not a readable Parquet table (damaged, or not Parquet): "
                              f"{type(exc).__name__}: {' '.join(str(exc).split())}") from None
        if twice:
            raise ConfigError(f"{path}: columns {twice} appear more than once; allowed: each column once")
    else:
        raise ConfigError(f"{path}: suffix {path.suffix!r}; allowed: .csv or .parquet")
    try:
        names = [c.strip() for c in table.column_names]  # ' trial ' is trial, as ' open' is open in a cell
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: its column names are not UTF-8; allowed: UTF-8 names") from None
    table = table.rename_columns(names)
    twice = sorted({c for c in names if names.count(c) > 1})
    if twice:
        raise ConfigError(f"{path}: columns {twice} appear more than once; allowed: each column once")
    return table


def _column(path: Path, table: pa.Table, name: str, typ: pa.DataType) -> pa.Array:
    """Column `name` as `typ`: a bool column is refused (true/false is no number), and a value that
    does not convert is named with its row."""
    col = table[name].combine_chunks()
    if pa.types.is_boolean(col.type):
        raise ConfigError(f"{path}: column {name!r} holds true/false values; allowed: {typ} values")
    try:
        return pc.cast(col, typ)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        pass
    for i, v in enumerate(col.to_pylist()):  # only on the way to the error: find the first value that fails
        if v is None:
            continue
        try:
            pc.cast(pa.array([v], col.type), typ)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
            raise ConfigError(f"{path}: column {name!r} is {v!r} at {_row(i)}; allowed: {typ} values") from None
    raise ConfigError(f"{path}: column {name!r} is {col.type}, not {typ}")


def _no_nulls(path: Path, col: pa.Array, label: str) -> None:
    if col.null_count:
        first = int(np.flatnonzero(pc.is_null(col).to_numpy(zero_copy_only=False))[0])
        raise ConfigError(f"{path}: column {label!r} is empty at {_row(first)} ({col.null_count} such rows); "
                          "allowed: a value in every row (leave out a run that diverged)")


def _names(col: pa.Array) -> pa.Array:
    return pc.utf8_trim_whitespace(col)  # ' open' is open, as a wide header's ' open/ol_map' is


def _long(path: Path, table: pa.Table) -> dict[str, pa.Array]:
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise ConfigError(f"{path}: columns {missing} are missing (has {table.column_names}); allowed layouts: {LAYOUTS}")
    out = {}
    for c, typ in COLUMNS.items():
        out[c] = _column(path, table, c, typ)
        _no_nulls(path, out[c], c)
    out[CONTROLLER], out[MAP] = _names(out[CONTROLLER]), _names(out[MAP])
    return out


def _wide(path: Path, table: pa.Table, inputs: list[str]) -> dict[str, pa.Array]:
    """The long columns of a wide table: one row per (task, input) with an error, in file order."""
    n = table.num_rows
    if TRIAL in table.column_names:
        trial = _column(path, table, TRIAL, pa.int64())
        _no_nulls(path, trial, TRIAL)
        trial = trial.to_numpy()
    else:
        trial = np.arange(n, dtype=np.int64)
    trials, controllers, maps, errors, rows, columns = [], [], [], [], [], []
    for name in inputs:
        controller, map_ = (part.strip() for part in name.split("/"))
        col = _column(path, table, name, pa.float64())
        keep = ~pc.is_null(col).to_numpy(zero_copy_only=False)
        if not keep.any():
            raise ConfigError(f"{path}: column {name!r} has no value; allowed: an error for at least one task")
        trials.append(trial[keep])
        controllers += [controller] * int(keep.sum())
        maps += [map_] * int(keep.sum())
        errors.append(col.to_numpy(zero_copy_only=False)[keep])
        rows.append(np.flatnonzero(keep))
        columns += [name] * int(keep.sum())
    out = {TRIAL: pa.array(np.concatenate(trials), pa.int64()), CONTROLLER: pa.array(controllers, pa.string()),
           MAP: pa.array(maps, pa.string()), ERROR: pa.array(np.concatenate(errors), pa.float64())}
    out["_row"] = pa.array(np.concatenate(rows), pa.int64())
    out["_column"] = pa.array(columns, pa.string())
    return out


def _is_pipeline_metrics(path: Path) -> bool:
    """Whether FILE is one of this pipeline's metrics files (data/metrics/<experiment>.parquet), from
    its footer alone (a file that is none, or no Parquet file, is `_read`'s to name)."""
    from g2p.artifacts.parquet import INTEGRITY_KEY

    if path.suffix.lower() != ".parquet" or not path.is_file():
        return False
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except READ_ERRORS:  # not a readable footer: `_read` says so
        return False
    return (INTEGRITY_KEY.encode() in (schema.metadata or {})
            and {S.EXPERIMENT, S.CONDITION, S.DIVERGED, S.ERROR, S.TRIAL, S.CONTROLLER, S.MAP} <= set(schema.names))


def _from_pipeline_metrics(path: Path) -> pa.Table:
    """A pipeline metrics file as the long layout, as the statistics stage reads it: its `error`
    column, every refinement, a diverged run left out (its task is then unpaired in that comparison,
    as the stage drops it). One error per task and input: a file of several learners per task or
    several conditions is refused (the stage's own report covers those: reports/stats.md, report.md)."""
    from g2p.analysis.tables import checked_metrics, read_metrics

    def refused(exc: CorruptArtifactError) -> ConfigError:  # a bad FILE, as every other one compare refuses
        return ConfigError(f"{path}: {exc.what}. The file is damaged: if it is a pipeline run's own, rebuild it with "
                           f"{rebuild_command(path)}; if not, write it again from what it was made from")

    try:
        t = read_metrics(path)  # verified: checksums, integrity record, the metrics columns
    except CorruptArtifactError as exc:
        if exc.what != INTEGRITY_MISMATCH:
            raise refused(exc) from None
        # Its pages are sound but its rows are not the record's: a table written from a metrics file
        # (pyarrow keeps the footer's metadata), e.g. one refinement's rows. Read as a table of its own.
        try:
            t = checked_metrics(_read(path), path)
        except CorruptArtifactError as bad:
            raise refused(bad) from None
        print(f"compare: {path} carries the integrity record of the pipeline metrics file it was written from, which "
              f"its rows no longer match (a filtered or edited copy): read as a metrics table of its own, unverified",
              file=sys.stderr)
    experiments = ", ".join(repr(e) for e in sorted(set(t[S.EXPERIMENT].to_pylist())))
    conditions = sorted(set(t[S.CONDITION].to_pylist()))
    if len(conditions) > 1:
        raise ConfigError(f"{path}: a metrics file of experiment {experiments} with {len(conditions)} conditions {conditions}; g2p compare "
                          f"takes one error per task and input, so allowed: a metrics file of one condition (e.g. "
                          f"data/metrics/switched_maps.parquet), or a CSV of the condition's rows")
    if S.LEARNER in t.column_names:
        per_trial = Counter(zip(t[S.TRIAL].to_pylist(), t[S.LEARNER].to_pylist()))
        learners = Counter(tr for tr, _ in per_trial)
        many = sorted(tr for tr, n in learners.items() if n > 1)
        if many:
            raise ConfigError(f"{path}: experiment {experiments} runs task {many[0]} under {learners[many[0]]} learners "
                              f"(learners x tasks); g2p compare takes one error per task and input, so allowed: a "
                              f"refinement study's metrics (one learner per task), or a CSV of one learner's rows")
    keep = pc.invert(t[S.DIVERGED])
    dropped = t.num_rows - pc.sum(keep.cast(pa.int64())).as_py()
    if dropped:
        print(f"compare: {path}: {dropped} diverged run(s) left out (their tasks count as unpaired)", file=sys.stderr)
    t = t.filter(keep)
    # the long layout's names are the metrics' own (TRIAL is S.TRIAL, ...); one refinement: one comparison
    return t.select([TRIAL, CONTROLLER, MAP, ERROR] + ([REFINEMENT] if len(set(t[REFINEMENT].to_pylist())) > 1 else []))


def read_errors(path: str | Path, unit: str = "rad") -> pa.Table:
    """FILE as the long layout (trial, controller, map, error in rad, refinement), checked: a known
    layout, every column of its type, finite errors within a full turn in `unit`, one error per
    (refinement, trial, input). One of the pipeline's metrics files is read as the statistics
    stage reads it (`_from_pipeline_metrics`)."""
    scale = check_unit(unit)
    path = Path(path)
    if _is_pipeline_metrics(path):
        if unit != "rad":
            raise ConfigError(f"--unit {unit}: {path} is one of the pipeline's metrics files, whose errors are in rad; "
                              f"allowed: rad")
        table = _from_pipeline_metrics(path)
    else:
        table = _read(path)
    names = table.column_names
    inputs = [c for c in names if c.count("/") == 1 and all(p.strip() for p in c.split("/"))]
    if inputs and any(c in names for c in (CONTROLLER, MAP, ERROR)):
        raise ConfigError(f"{path}: mixes the long layout's columns with input columns {inputs}; allowed layouts: {LAYOUTS}")
    known = set(inputs) | {TRIAL, REFINEMENT} | (set() if inputs else set(COLUMNS))
    unknown = [c for c in names if c not in known]
    if unknown:
        unnamed = (" (an unnamed column: the row names R's write.csv writes; name it trial, or write without them: "
                   "row.names = FALSE)") if "" in unknown else ""
        raise ConfigError(f"{path}: columns {unknown} are not part of a layout (has {names}){unnamed}; allowed layouts: "
                          f"{LAYOUTS}")
    out = _wide(path, table, inputs) if inputs else _long(path, table)
    row, column = out.pop("_row", None), out.pop("_column", None)
    row = np.arange(len(out[ERROR])) if row is None else row.to_numpy()  # the file's row of each error

    def at(i: int) -> str:  # where error i is in the file
        return _row(int(row[i])) + ("" if column is None else f", column {column[i].as_py()!r}")

    if REFINEMENT in names:
        ref = _column(path, table, REFINEMENT, pa.int64())
        _no_nulls(path, ref, REFINEMENT)
        out[REFINEMENT] = pa.array(ref.to_numpy()[row], pa.int64())
        bad = np.flatnonzero(out[REFINEMENT].to_numpy() < 0)
        if bad.size:
            raise ConfigError(f"{path}: refinement is {out[REFINEMENT][int(bad[0])]} at {_row(int(row[bad[0]]))}; "
                              "allowed: integers >= 0")
    else:
        out[REFINEMENT] = pa.array(np.full(len(out[ERROR]), NO_REFINEMENT), pa.int64())
    t = pa.table(out)
    if t.num_rows == 0:
        raise ConfigError(f"{path}: holds no error; allowed layouts: {LAYOUTS}")
    err = t[ERROR].to_numpy()
    bad = np.flatnonzero(~np.isfinite(err))
    if bad.size:
        missing = "a null" if path.suffix.lower() == ".parquet" else "an empty cell"
        raise ConfigError(f"{path}: error is {err[bad[0]]} at {at(bad[0])}; allowed: finite errors in {unit} (leave out "
                          f"a run that diverged: {missing} in the wide layout, its row left out in the long one)")
    bad = np.flatnonzero((err < 0) | (err > MAX_ERROR / scale))
    if bad.size:
        other = "" if unit == "deg" or err[bad[0]] < 0 else " (errors in degrees: --unit deg)"
        raise ConfigError(f"{path}: error is {err[bad[0]]} at {at(bad[0])}; allowed: a tracking error "
                          f"(an RMSE of joint angles) in {unit}, 0..{MAX_ERROR / scale:.4g}{other}")
    if unit == "rad" and err.min() > DEGREES_HINT:  # plausible rad, but not for every task at once
        print(f"compare: {path}: every error is above {DEGREES_HINT:g} rad (the smallest {err.min():.4g}); if they are "
              f"degrees, pass --unit deg (the p-values are the same either way, the means are not)", file=sys.stderr)
    if scale != 1.0:
        t = t.set_column(t.column_names.index(ERROR), ERROR, pa.array(err * scale, pa.float64()))
    keys = list(zip(*(t[c].to_pylist() for c in (REFINEMENT, TRIAL, CONTROLLER, MAP))))
    seen: set = set()
    for i, k in enumerate(keys):
        if k in seen:
            what = "(refinement, trial, controller, map)" if REFINEMENT in names else "(trial, controller, map)"
            shown = k if REFINEMENT in names else k[1:]
            raise ConfigError(f"{path}: {_row(int(row[i]))} repeats {what} {shown}; allowed: one error per task and input")
        seen.add(k)
    return t


def _parse_input(text: str, what: str) -> tuple[str, str]:
    """A `--pair` input, `controller/map` as the wide layout names a column (e.g. closed/main)."""
    controller, sep, map_ = str(text).strip().partition("/")
    if not sep or not controller.strip() or not map_.strip() or "/" in map_:
        raise ConfigError(f"{what}: {text!r} is not an input; allowed: controller/map as the file's wide columns or long "
                          f"rows name it, e.g. closed/main or open/ol_map")
    return controller.strip(), map_.strip()


def compare_config(overrides: Sequence[str] = (), pairs: Sequence[Sequence[str]] | None = None) -> dict:
    """The config `g2p compare` reads: conf/'s with the overrides, which may set only `stats.*`
    keys, and only the `stats` section checked (schema and its own rules): the pipeline's checks
    that tie it to an experiment's rows, the figures or the claims do not apply to a file.

    `pairs` ([A, B] per `--pair`, each controller/map) replace `stats.pairs`; an input's controller
    or map that `stats.labels` does not name is labelled with its own name."""
    from g2p import config
    from g2p import validate as checks

    for o in overrides:
        key = o.lstrip("+~").split("=", 1)[0]
        if not key.startswith("stats."):
            raise ConfigError(f"override {o!r}: g2p compare reads only the stats section; allowed: stats.* overrides "
                              f"(e.g. stats.n_boot=2000, stats.tests=[paired_t])")
        section_key = key.split(".")[1]
        if section_key not in READ + NOT_READ:
            raise ConfigError(f"override {o!r}: config key stats.{section_key} is not a known key; allowed keys of stats "
                              f"for g2p compare: {sorted(READ)}")
        if section_key in NOT_READ:
            raise ConfigError(f"override {o!r}: {key} names what the statistics stage reads from the pipeline's "
                              f"metrics; g2p compare reads FILE instead, so it would change nothing. Allowed: the "
                              f"other stats.* keys ({', '.join(sorted(READ))})")
    cfg = config.resolved(list(overrides))
    checks.validate_section(cfg, "stats")
    if pairs:
        stats = cfg["stats"]
        configured = {tuple((p[r]["controller"], p[r]["map"]) for r in "ab"): p for p in stats["pairs"]}
        given = []
        for i, (a, b) in enumerate(pairs):
            arms = [_parse_input(x, f"--pair {i + 1}, input {r}") for x, r in ((a, "A"), (b, "B"))]
            if arms[0] == arms[1]:
                raise ConfigError(f"--pair {a} {b}: compares {a!r} with itself; allowed: two different inputs")
            for controller, map_ in arms:
                stats["labels"]["controller"].setdefault(controller, controller)
                stats["labels"]["map"].setdefault(map_, map_)
            pid = f"{'_'.join(arms[0])}_vs_{'_'.join(arms[1])}"
            if any(g["id"] == pid for g in given):
                raise ConfigError(f"--pair {a} {b}: is given twice; allowed: each pair once")
            given.append(configured.get(tuple(arms)) or {  # a configured pair keeps its id and published p
                "id": pid, "a": dict(zip(("controller", "map"), arms[0])), "b": dict(zip(("controller", "map"), arms[1])),
                "published_anova_p": None})
        stats["pairs"] = given
    load_settings(cfg)
    return cfg


def compare_file(path: str | Path, cfg: Mapping[str, Any], unit: str = "rad") -> pa.Table:
    """STATS_SCHEMA rows (errors in rad): every configured pair compared on FILE's errors (see the
    module doc), per refinement when the file has them. The bootstrap draws from its own stream
    (`compare_bootstrap`), never one of the study's."""
    settings = load_settings(cfg)
    t = read_errors(path, unit)
    err = {(r, tr, c, m): e for r, tr, c, m, e in zip(*(t[k].to_pylist() for k in (REFINEMENT, TRIAL, CONTROLLER, MAP, ERROR)))}
    inputs = sorted({(c, m) for _, _, c, m in err})
    refinements = sorted({r for r, *_ in err})
    trials_of: dict[tuple, set] = {}  # (refinement, controller, map) -> its trials
    tasks_at: dict[int, set] = {}  # refinement -> the trials the file has an error of, under any input
    for r, tr, c, m in err:
        trials_of.setdefault((r, c, m), set()).add(tr)
        tasks_at.setdefault(r, set()).add(tr)
    # every pair's inputs before any pair's bootstrap: a pair the file lacks an input of is left out
    # and named under the table (a file of one experiment's rows need not hold every configured pair)
    absent = {p.id: [x for x in ((a.controller, a.map) for a in (p.a, p.b)) if x not in inputs] for p in settings.pairs}
    if all(absent.values()):
        needs = "; ".join(f"{pid} needs {', '.join(f'{c}/{m}' for c, m in need)}" for pid, need in absent.items())
        head = f"{path}: no pair (stats.pairs) has both its inputs in the file ({needs}). The file has "
        if len(inputs) < 2:
            raise ConfigError(f"{head}the one input {'/'.join(inputs[0])}; allowed: a file of two inputs per task or more")
        raise ConfigError(f"{head}{', '.join(f'{c}/{m}' for c, m in inputs)}; allowed: compare two of them with --pair A B, "
                          f"e.g. g2p compare {path} --pair {'/'.join(inputs[-1])} {'/'.join(inputs[0])}")
    rows: list[dict] = []
    notes: list[str] = []
    for i, pair in enumerate(settings.pairs):
        if absent[pair.id]:
            continue
        need = [(a.controller, a.map) for a in (pair.a, pair.b)]
        done = 0
        for r in refinements:
            has = [trials_of.get((r, *x), set()) for x in need]
            trials = sorted(has[0] & has[1])
            if not trials:
                continue
            a = np.array([err[(r, tr, *need[0])] for tr in trials])
            b = np.array([err[(r, tr, *need[1])] for tr in trials])
            only = len(tasks_at[r]) - len(trials)  # the file's tasks at r without both (the stage counts them so)
            rng = streams.rng(settings.bootstrap_seed, "compare_bootstrap", i, r)
            if batch_size(2 * len(trials), settings.n_boot, settings.bootstrap_max_values):  # long work: say so
                print(f"compare: pair {pair.id}" + (f", refinement {r}" if len(refinements) > 1 else "") +
                      f": {len(trials)} trials x {settings.n_boot} resamples, in batches of "
                      f"{settings.bootstrap_max_values:,} values", file=sys.stderr, flush=True)
            rows += compare_paired(a, b, pair.a, pair.b, settings, rng, pair_id=pair.id, refinement=r,
                                   last_refinement=r == refinements[-1], n_dropped=only,
                                   dropped=f"{only} trial(s) without both inputs" if only else "")
            done += 1
        if not done:
            raise ConfigError(f"{path}: pair {pair.id!r}: no trial has an error under both {need[0]} and {need[1]}"
                              + (" at the same refinement" if len(refinements) > 1 else ""))
        if rows[-1][S.REFINEMENT] != refinements[-1]:
            notes.append(f"pair {pair.id}: no task has both its inputs at refinement {refinements[-1]}, the file's last, "
                         f"so its last-refinement tests (and the published p beside them) are not computed; its last "
                         f"compared refinement is {rows[-1][S.REFINEMENT]}")
    used = {(a.controller, a.map) for p in settings.pairs for a in (p.a, p.b)}
    rows_of = Counter((c, m) for _, _, c, m in err)
    unused = {x: rows_of[x] for x in inputs if x not in used}
    out = pa.Table.from_pylist(rows, schema=S.STATS_SCHEMA)
    return out.replace_schema_metadata({UNUSED_KEY: json.dumps([[c, m, n] for (c, m), n in unused.items()]),
                                        SKIPPED_KEY: json.dumps({k: v for k, v in absent.items() if v}),
                                        NOTES_KEY: json.dumps(notes)})


def _lower(row: Mapping[str, Any]) -> str:
    """Which of the pair's inputs has the lower mean error: A, B, or "equal"."""
    if row[S.MEAN_A] == row[S.MEAN_B]:
        return "equal"
    return "A" if row[S.MEAN_A] < row[S.MEAN_B] else "B"


def format_comparison(table: pa.Table, cfg: Mapping[str, Any], unit: str = "rad") -> str:
    """A plain-text table of `compare_file`'s rows, means and intervals in `unit`, the published ANOVA
    p-value beside the ANOVA of the last refinement (the paper's test is on the last-refinement
    errors), * where p < alpha. "unpaired": tasks with an error under only one of the pair's inputs."""
    per_unit = 1.0 / check_unit(unit)
    settings = load_settings(cfg)
    published = {p.id: p.published_anova_p for p in settings.pairs}
    level = f"{100 * settings.ci_level:g} %"
    per_ref = len(set(table[S.REFINEMENT].to_pylist())) > 1
    ref_head = f"{'ref':>4} " if per_ref else ""
    rows = table.to_pylist()
    legend = {r[S.PAIR_ID]: f"{r[S.PAIR_ID]}: A = {r[S.INPUT_A]}, B = {r[S.INPUT_B]}" for r in rows}
    lines = [f"errors in {unit}; * p < alpha = {settings.alpha:g}; unpaired: the file's tasks without both of the pair's "
             "inputs (every test, the ANOVA too, runs on the tasks with both)",
             *legend.values(),
             f"{'pair':<34} {ref_head}{'n':>5} {'unpaired':>8} {'mean A':>8} {'mean B':>8} "
             f"{'A - B [' + level + ' interval]':>28} {'test':<20} {'statistic':>10} {'p':>12} {'published p':>11}  "
             f"{'lower mean':<10}  effect size"]
    for r in rows:
        pub = published.get(r[S.PAIR_ID]) if r[S.TEST] == ANOVA and r[S.LAST_REFINEMENT] else None
        note = "" if r[S.OUTCOME] == OK else f"  ({r[S.OUTCOME]})"
        mean_a, mean_b, d, lo, hi = (per_unit * r[k] for k in (S.MEAN_A, S.MEAN_B, S.MEAN_DIFFERENCE, S.CI_LOW, S.CI_HIGH))
        diff = f"{d:+.4f} [{lo:+.4f}, {hi:+.4f}]"
        ref = f"{r[S.REFINEMENT]:>4} " if per_ref else ""
        lines.append(f"{r[S.PAIR_ID]:<34} {ref}{r[S.N_PAIRS]:>5} {r[S.N_DROPPED]:>8} {mean_a:>8.4f} {mean_b:>8.4f} {diff:>28} "
                     f"{r[S.TEST]:<20} {r[S.STATISTIC]:>10.4g} {r[S.P_VALUE]:>11.4e}{'*' if r[S.SIGNIFICANT] else ' '} "
                     f"{'' if pub is None else f'{pub:.4e}':>11}  {_lower(r):<10}  {r[S.EFFECT_SIZE_NAME]} "
                     f"{r[S.EFFECT_SIZE]:.3f}{note}")
    lines += json.loads((table.schema.metadata or {}).get(NOTES_KEY.encode(), b"[]"))
    skipped = json.loads((table.schema.metadata or {}).get(SKIPPED_KEY.encode(), b"{}"))
    for pid, need in skipped.items():
        lines.append(f"not compared: pair {pid} needs {', '.join(f'{c}/{m}' for c, m in need)}, "
                     "which the file does not have")
    unused = json.loads((table.schema.metadata or {}).get(UNUSED_KEY.encode(), b"[]"))
    if unused:  # a misspelt input, or one the configured pairs do not compare
        lines.append("left out, compared by no pair: " + ", ".join(
            f"({c}, {m}) {n} row(s)" for c, m, n in unused))
    return "\n".join(lines)
