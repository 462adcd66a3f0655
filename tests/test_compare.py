"""`g2p compare FILE`: the statistics stage's tests on per-trial errors from a file (the published
data, or another study's), checked against scipy directly; bad files are refused by name."""

from __future__ import annotations

import csv

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy import stats as sps

from g2p import config
from g2p.analysis.external import compare_file
from g2p.cli import main as cli_main
from g2p.config import ConfigError

ROWS = (("open", "ol_map", 0.10), ("closed", "cl_map", 0.0), ("open", "cl_map", 0.06), ("closed", "ol_map", 0.02))


@pytest.fixture(scope="module")
def cfg():
    return config.load(["stats.n_boot=500"])


def errors(n=30, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.05, 0.3, n)
    return {(c, m): base + off + rng.normal(0, 0.02, n) for c, m, off in ROWS}


def write_csv(path, errs, drop=()):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "controller", "map", "error"])
        for (c, m), e in errs.items():
            for t, v in enumerate(e):
                if (t, c, m) not in drop:
                    w.writerow([t, c, m, repr(float(v))])
    return path


def test_p_values_are_scipys_on_the_paired_trials(cfg, tmp_path):
    errs = errors()
    # trial 3 lacks its closed-loop OL-map run: that pair uses the other 29 tasks, the other pair all 30
    path = write_csv(tmp_path / "e.csv", errs, drop={(3, "closed", "ol_map")})
    out = compare_file(path, cfg).to_pylist()
    got = {(r["pair_id"], r["test"]): r for r in out}
    for pair in cfg["stats"]["pairs"]:
        a, b = errs[(pair["a"]["controller"], pair["a"]["map"])], errs[(pair["b"]["controller"], pair["b"]["map"])]
        keep = np.ones(a.size, bool)
        if ("closed", "ol_map") in {(pair[s]["controller"], pair[s]["map"]) for s in "ab"}:
            keep[3] = False
        a, b = a[keep], b[keep]
        anova = got[(pair["id"], "anova_f_oneway")]
        assert anova["n"] == keep.sum() and anova["n_dropped"] == (~keep).sum()
        assert anova["p_value"] == pytest.approx(sps.f_oneway(a, b).pvalue, rel=1e-12)
        assert got[(pair["id"], "paired_t")]["p_value"] == pytest.approx(sps.ttest_rel(a, b).pvalue, rel=1e-12)
        assert got[(pair["id"], "wilcoxon_signed_rank")]["p_value"] == pytest.approx(sps.wilcoxon(a - b).pvalue, rel=1e-12)
        assert anova["mean_difference"] == pytest.approx(np.mean(a - b))
        assert anova["ci_low"] < np.mean(a - b) < anova["ci_high"]
    # Parquet gives the same table; the command prints each pair's tests with the published p beside the ANOVA
    t = pa.table({"trial": [t for e in errs.values() for t in range(e.size)],
                  "controller": [c for (c, _), e in errs.items() for _ in e], "map": [m for (_, m), e in errs.items() for _ in e],
                  "error": np.concatenate(list(errs.values()))})
    pq.write_table(t, tmp_path / "e.parquet")
    full = compare_file(write_csv(tmp_path / "full.csv", errs), cfg)
    assert compare_file(tmp_path / "e.parquet", cfg).equals(full)


def test_the_command_prints_the_published_p_beside_the_anova(tmp_path, capsys):
    assert cli_main(["compare", str(write_csv(tmp_path / "e.csv", errors())), "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out.splitlines()
    anova = [ln for ln in out if "anova_f_oneway" in ln]
    assert len(anova) == 2 and any("1.0234e-07" in ln for ln in anova) and any("3.0927e-04" in ln for ln in anova)


@pytest.mark.parametrize("edit, message", [
    (lambda rows: [r[:3] for r in rows], r"columns \['error'\] are missing"),
    (lambda rows: rows[:1] + [[rows[1][0], rows[1][1], rows[1][2], "nan"]] + rows[2:], r"column 'error' is empty or NaN at row 0"),
    (lambda rows: rows[:2] + [[rows[2][0], rows[2][1], rows[2][2], "inf"]] + rows[3:], r"error is inf at row 1"),
    (lambda rows: rows + [rows[1]], r"repeats \(trial, controller, map\) \(0, 'open', 'ol_map'\)"),
    (lambda rows: rows[:1] + [r for r in rows[1:] if r[2] != "cl_map"], r"needs inputs \[\('closed', 'cl_map'\)\]"),
    (lambda rows: rows[:1] + [["x", *r[1:]] for r in rows[1:]], r"column 'trial' is string, not int64"),
])
def test_bad_files_are_refused_naming_what_is_wrong(cfg, tmp_path, edit, message):
    path = write_csv(tmp_path / "e.csv", errors(n=8))
    with open(path) as f:
        rows = list(csv.reader(f))
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(edit(rows))
    with pytest.raises(ConfigError, match=message):
        compare_file(path, cfg)
    with pytest.raises(ConfigError, match=r"suffix '\.txt'; allowed: \.csv or \.parquet"):
        compare_file(path.rename(tmp_path / "e.txt"), cfg)
