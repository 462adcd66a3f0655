"""`g2p compare FILE`: the statistics stage's tests on per-trial errors from a file (the published
data, or another study's), checked against scipy directly; bad files are refused by name."""

from __future__ import annotations

import csv
import re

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
    (lambda rows: rows[:1] + [[rows[1][0], rows[1][1], rows[1][2], "nan"]] + rows[2:], r"error is nan at row 0 "),
    (lambda rows: rows[:1] + [[rows[1][0], rows[1][1], rows[1][2], ""]] + rows[2:], r"column 'error' is empty at row 0 "),
    (lambda rows: rows[:2] + [[rows[2][0], rows[2][1], rows[2][2], "inf"]] + rows[3:], r"error is inf at row 1 "),
    (lambda rows: rows[:2] + [[rows[2][0], rows[2][1], rows[2][2], "-0.1"]] + rows[3:], r"error is -0.1 at row 1 .*0..6.283"),
    (lambda rows: rows[:2] + [[rows[2][0], rows[2][1], rows[2][2], "1e308"]] + rows[3:], r"error is 1e\+308 at row 1 "),
    (lambda rows: rows[:1] + [[*r[:3], "true"] for r in rows[1:]], r"column 'error' holds true/false values"),
    (lambda rows: [rows[0][:3] + ["trial"]] + rows[1:], r"columns \['trial'\] appear more than once"),
    (lambda rows: rows + [rows[1]], r"repeats \(trial, controller, map\) \(0, 'open', 'ol_map'\)"),
    (lambda rows: rows[:1] + [r for r in rows[1:] if r[2] != "cl_map"],
     r"no pair \(stats.pairs\) has both its inputs in the file \(closed_loop_cl_map_vs_ol_map needs closed/cl_map; "
     r"open_loop_ol_map_vs_cl_map needs open/cl_map\)\. The file has closed/ol_map, open/ol_map; allowed: compare two "
     r"of them with --pair A B"),
    (lambda rows: rows[:1] + [r for r in rows[1:] if (r[1], r[2]) == ("open", "ol_map")],
     r"the one input open/ol_map; allowed: a file of two inputs per task or more"),
    (lambda rows: rows[:1] + [["x", *r[1:]] for r in rows[1:]], r"column 'trial' is 'x' at row 0 .*allowed: int64"),
    (lambda rows: rows[:2] + [["1.5", *rows[2][1:]]] + rows[3:], r"column 'trial' is 1.5 at row 1 .*allowed: int64"),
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


def test_a_pair_the_file_lacks_is_named_and_any_two_inputs_compare_with_pair(tmp_path, capsys):
    """A file of one experiment's inputs need not hold every configured pair: those it lacks are
    named under the table; --pair A B compares any two of its inputs (labels: their own names), with
    means, differences and p-values one can check by hand."""
    closed, opened = np.array([0.1, 0.12, 0.2, 0.15, 0.1]), np.array([0.2, 0.25, 0.3, 0.22, 0.4])
    path = tmp_path / "ocl.csv"
    path.write_text("trial,open/main,closed/main\n" + "".join(f"{t},{float(o)!r},{float(c)!r}\n" for t, (o, c) in enumerate(zip(opened, closed))))
    assert cli_main(["compare", str(path), "stats.n_boot=200"]) == 2  # no configured pair: what to do instead
    err = capsys.readouterr().err
    assert f"allowed: compare two of them with --pair A B, e.g. g2p compare {path} --pair open/main closed/main" in err, err
    assert cli_main(["compare", str(path), "--pair", "closed/main", "open/main", "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out
    assert "closed_main_vs_open_main: A = closed loop + main, B = open loop + main" in out, out
    t = [ln for ln in out.splitlines() if ln.startswith("closed_main_vs_open_main") and "paired_t" in ln][0]
    assert f"{closed.mean():.4f}" in t and f"{opened.mean():.4f}" in t and f"{(closed - opened).mean():+.4f}" in t, t
    assert f"{sps.ttest_rel(closed, opened).pvalue:.4e}" in t and t.split()[-3] == "A", t  # lower mean: A (closed)
    for bad, said in ((["closed/main", "closed/main"], "compares 'closed/main' with itself"),
                      (["closed", "open/main"], "--pair 1, input A: 'closed' is not an input; allowed: controller/map"),
                      (["closed/main", "closd/main"], "closed_main_vs_closd_main needs closd/main"),
                      (["closed/main", "open/main", "--pair", "closed/main", "open/main"], "is given twice")):
        assert cli_main(["compare", str(path), "--pair", *bad]) == 2
        assert said in capsys.readouterr().err
    # a configured pair whose inputs the file lacks is left out and named; the other is compared
    half = tmp_path / "half.csv"
    half.write_text("closed/cl_map,closed/ol_map\n" + "".join(f"{float(c)!r},{float(o)!r}\n" for o, c in zip(opened, closed)))
    assert cli_main(["compare", str(half), "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out
    assert sum("closed_loop_cl_map_vs_ol_map" in ln for ln in out.splitlines()) == 4, out  # its legend and 3 tests
    assert ("not compared: pair open_loop_ol_map_vs_cl_map needs open/ol_map, open/cl_map, which the "
            "file does not have") in out, out


def write_wide(path, errs, blank=(), trial=True):
    names = [f"{c}/{m}" for c, m in errs]
    n = len(next(iter(errs.values())))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow((["trial"] if trial else []) + names)
        for t in range(n):
            cells = ["" if (t, c, m) in blank else repr(float(e[t])) for (c, m), e in errs.items()]
            w.writerow(([t] if trial else []) + cells)
    return path


def test_the_wide_layout_is_the_long_one(cfg, tmp_path):
    # One column per input ('controller/map'), one row per task; an empty cell is a missing run.
    errs = errors(n=12, seed=3)
    drop = {(5, "closed", "ol_map")}
    long = compare_file(write_csv(tmp_path / "long.csv", errs, drop=drop), cfg)
    assert compare_file(write_wide(tmp_path / "wide.csv", errs, blank=drop), cfg).equals(long)
    # without a trial column, row i is task i; Parquet reads as CSV does
    assert compare_file(write_wide(tmp_path / "rows.csv", errs, blank=drop, trial=False), cfg).equals(long)
    wide = {f"{c}/{m}": pa.array([None if (t, c, m) in drop else float(v) for t, v in enumerate(e)], pa.float64())
            for (c, m), e in errs.items()}
    pq.write_table(pa.table(wide), tmp_path / "wide.parquet")
    assert compare_file(tmp_path / "wide.parquet", cfg).equals(long)


def test_a_refinement_column_compares_each_refinement_and_flags_the_last(cfg, tmp_path):
    by_ref = {r: errors(n=10, seed=10 + r) for r in (1, 2, 5)}
    path = tmp_path / "refs.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["refinement", "trial", "controller", "map", "error"])
        for r, errs in by_ref.items():
            for (c, m), e in errs.items():
                w.writerows([r, t, c, m, repr(float(v))] for t, v in enumerate(e))
    out = compare_file(path, cfg).to_pylist()
    assert sorted({r["refinement"] for r in out}) == [1, 2, 5]
    assert {r["refinement"] for r in out if r["last_refinement"]} == {5}
    for r, errs in by_ref.items():
        alone = {(x["pair_id"], x["test"]): x for x in compare_file(write_csv(tmp_path / f"r{r}.csv", errs), cfg).to_pylist()}
        for x in (x for x in out if x["refinement"] == r):
            assert x["p_value"] == alone[(x["pair_id"], x["test"])]["p_value"]
            assert x["mean_difference"] == alone[(x["pair_id"], x["test"])]["mean_difference"]


def test_the_printed_table_gives_the_published_p_at_the_last_refinement_only(cfg, tmp_path, capsys):
    path = tmp_path / "refs.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["refinement", "trial", "controller", "map", "error"])
        for r in (1, 2):
            for (c, m), e in errors(n=10, seed=r).items():
                w.writerows([r, t, c, m, repr(float(v))] for t, v in enumerate(e))
    assert cli_main(["compare", str(path), "stats.n_boot=200"]) == 0
    anova = [ln.split() for ln in capsys.readouterr().out.splitlines() if "anova_f_oneway" in ln]
    assert len(anova) == 4
    published = {"1.0234e-07", "3.0927e-04"}
    assert all(not published & set(ln) for ln in anova if ln[1] == "1")
    assert all(published & set(ln) for ln in anova if ln[1] == "2")


def test_errors_in_degrees_give_the_same_statistics_and_print_in_degrees(cfg, tmp_path, capsys):
    errs = errors(n=12)
    rad = compare_file(write_csv(tmp_path / "rad.csv", errs), cfg)
    deg = compare_file(write_csv(tmp_path / "deg.csv", {k: np.degrees(v) for k, v in errs.items()}), cfg, "deg")
    for a, b in zip(rad.to_pylist(), deg.to_pylist()):  # the rows are in rad either way
        assert a.keys() == b.keys()
        for k, v in a.items():
            assert v == (pytest.approx(b[k], rel=1e-9, abs=1e-15) if isinstance(v, float) else b[k]), k
    # the option may come before or after the file, the overrides after either, or after --
    assert cli_main(["compare", str(tmp_path / "deg.csv"), "--unit", "deg", "--", "stats.n_boot=200"]) == 0
    capsys.readouterr()
    assert cli_main(["compare", str(tmp_path / "deg.csv"), "--unit", "deg", "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("errors in deg;")
    row = next(ln.split() for ln in out if "anova_f_oneway" in ln)
    first = next(r for r in rad.to_pylist() if r["test"] == "anova_f_oneway")
    assert float(row[3]) == pytest.approx(np.degrees(first["mean_a"]), abs=1e-4)  # the means are printed in degrees
    # the bound follows the unit: 16.2 is refused in rad, read in degrees; 361 degrees is refused
    path = tmp_path / "w.csv"
    for value, unit, ok in (("16.2", "rad", False), ("16.2", "deg", True), ("361", "deg", False)):
        with open(path, "w", newline="") as f:
            csv.writer(f).writerows([["open/ol_map", "closed/cl_map", "open/cl_map", "closed/ol_map"]]
                                    + [[value, "9.1", "12", "10"], ["14", "8", "11", "9.5"], ["15", "8.5", "12.5", "9"]])
        if ok:
            assert compare_file(path, cfg, unit).num_rows
        else:
            with pytest.raises(ConfigError, match=rf"error is {float(value)} at row 0 .*in {unit}, 0..{360 if unit == 'deg' else 6.283}"):
                compare_file(path, cfg, unit)
    assert cli_main(["compare", "--unit", "grad", str(path)]) == 2
    assert "unit 'grad'; allowed: ['deg', 'rad']" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        cli_main(["compare", str(path), "--unit", "deg", "stats.n_boot=200", "--bogus"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "unrecognized arguments: stats.n_boot=200 --bogus" in err
    assert err.startswith("usage: g2p compare "), err  # the subcommand's own usage, not g2p's
    with pytest.raises(SystemExit):
        cli_main(["record", "cyclical", "--trail", "1"])
    assert capsys.readouterr().err.startswith("usage: g2p record ")


@pytest.mark.parametrize("header, row, message", [
    (["trial", "open/ol_map", "speed"], ["0", "0.1", "3"], r"columns \['speed'\] are not part of a layout"),
    (["trial", "open/ol_map", "error"], ["0", "0.1", "0.2"], r"mixes the long layout's columns with input columns"),
    (["trial", "open/ol_map", "closed/cl_map"], ["0", "x", "0.2"], r"column 'open/ol_map' is 'x' at row 0 .*allowed: double"),
    (["trial", "open/ol_map", "closed/cl_map"], ["0", "NaN", "0.2"], r"error is nan at row 0 .*an empty cell in the wide"),
    (["trial", "open/ol_map", "closed/cl_map"], ["0", "16.2", "9.1"], r"error is 16.2 at row 0 .*in rad, 0..6.283 \(errors in degrees: --unit deg\)"),
    (["trial", "open/ol_map", "closed/cl_map"], ["0", "", "0.2"], r"column 'open/ol_map' has no value"),
    (["trial", "open/ol_map", "open/ol_map"], ["0", "0.1", "0.2"], r"columns \['open/ol_map'\] appear more than once"),
    (["trial", "open/ol_map", "closed/cl_map"], ["0", "inf", "0.2"], r"error is inf at row 0"),
    (["refinement", "open/ol_map", "closed/cl_map"], ["-1", "0.1", "0.2"], r"refinement is -1 at row 0"),
    (["trial", "open/ol_map", "closed/cl_map"], ["", "0.1", "0.2"], r"column 'trial' is empty at row 0"),
    (["trial", "open/ol_map", "closed/cl_map"], ["true", "0.1", "0.2"], r"column 'trial' holds true/false values"),
])
def test_bad_wide_files_are_refused_naming_what_is_wrong(cfg, tmp_path, header, row, message):
    path = tmp_path / "w.csv"
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([header, row, row])
    with pytest.raises(ConfigError, match=message):
        compare_file(path, cfg)


def test_a_repeated_task_in_the_wide_layout_is_refused(cfg, tmp_path):
    path = write_wide(tmp_path / "w.csv", errors(n=4))
    with open(path) as f:
        rows = list(csv.reader(f))
    rows[2][0] = rows[1][0]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(ConfigError, match=r"row 1 \(counted from 0 below the header\) repeats \(trial, controller, map\) "
                                          r"\(0, 'open', 'ol_map'\)"):
        compare_file(path, cfg)


def test_files_that_are_not_tables_are_refused(cfg, tmp_path):
    with pytest.raises(ConfigError, match=r"is a directory"):
        compare_file(tmp_path, cfg)
    latin = tmp_path / "latin.csv"
    latin.write_bytes("trial,caf\xe9\n0,0.1\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8"):
        compare_file(latin, cfg)


def test_names_are_trimmed_in_both_layouts_and_the_printout_counts_what_was_left_out(cfg, tmp_path, capsys):
    errs = errors(n=10, seed=5)
    path = write_csv(tmp_path / "e.csv", errs, drop={(4, "closed", "ol_map")})
    with open(path) as f:
        rows = list(csv.reader(f))
    with open(tmp_path / "spaced.csv", "w", newline="") as f:
        csv.writer(f).writerows([rows[0]] + [[r[0], f" {r[1]}", f"{r[2]} ", r[3]] for r in rows[1:]])
    assert compare_file(tmp_path / "spaced.csv", cfg).equals(compare_file(path, cfg))
    assert cli_main(["compare", str(path), "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("errors in rad; * p < alpha = 0.05") and out[3].split()[1:3] == ["n", "unpaired"]
    assert out[1:3] == ["closed_loop_cl_map_vs_ol_map: A = closed loop + CL map, B = closed loop + OL map",
                        "open_loop_ol_map_vs_cl_map: A = open loop + OL map, B = open loop + CL map"]
    closed = [ln.split() for ln in out if ln.startswith("closed") and "anova" in ln]
    assert closed and closed[0][1:3] == ["9", "1"], closed  # 9 paired tasks, 1 with one input only


def test_what_a_researcher_hands_it_is_read_or_refused_by_name(cfg, tmp_path, capsys):
    """The whole class of files a user has: padded headers are trimmed; a spreadsheet, UTF-16 text, a
    device, a Parquet file whose page checksums fail are refused by name; an input no pair compares
    is named in the printout, never dropped silently; a NaN in the wide layout names its column."""
    errs = errors(n=12, seed=3)
    path = write_csv(tmp_path / "e.csv", errs)
    text = path.read_text()
    padded = tmp_path / "padded.csv"
    padded.write_text(" trial , controller,map , error \n" + text.split("\n", 1)[1])
    assert compare_file(padded, cfg).equals(compare_file(path, cfg))
    for name, data, message in [("book.csv", b"PK\x03\x04\x14\x00\x00\x00" + bytes(40), r"holds NUL bytes: a binary file"),
                                ("utf16.csv", text.encode("utf-16"), r"holds NUL bytes: .* or UTF-16 text"),
                                ("latin.csv", (text + "0,caf\xe9,ol_map,0.1\n").encode("latin-1"),
                                 r"byte \d+ is not UTF-8 .*save it as UTF-8")]:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ConfigError, match=rf"{name}: {message}"):
            compare_file(tmp_path / name, cfg)
    with pytest.raises(ConfigError, match=r"/dev/null: is not a regular file"):
        compare_file("/dev/null", cfg)
    # A Parquet file written with page checksums, one byte of its data changed: refused, not read.
    t = pa.table({"trial": np.repeat(np.arange(12), 4), "controller": [c for _ in range(12) for c, _, _ in ROWS],
                  "map": [m for _ in range(12) for _, m, _ in ROWS],
                  "error": np.stack([errs[(c, m)] for c, m, _ in ROWS], 1).ravel()})
    pq.write_table(t, tmp_path / "e.parquet", write_page_checksum=True, compression="none")
    assert compare_file(tmp_path / "e.parquet", cfg).equals(compare_file(path, cfg))
    raw = bytearray((tmp_path / "e.parquet").read_bytes())
    at = raw.find(np.float64(t["error"][5].as_py()).tobytes())
    raw[at] ^= 0x01
    (tmp_path / "flip.parquet").write_bytes(bytes(raw))
    with pytest.raises(ConfigError, match=r"flip.parquet: not a readable Parquet table \(damaged, or not Parquet\): "
                                          r".*CRC checksum verification failed"):
        compare_file(tmp_path / "flip.parquet", cfg)
    # A misspelt input is compared by no pair: the printout names it and its rows.
    (tmp_path / "typo.csv").write_text(text + "3,closd,ol_map,0.2\n")
    assert cli_main(["compare", str(tmp_path / "typo.csv"), "stats.n_boot=200"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "left out, compared by no pair: (closd, ol_map) 1 row(s)"
    wide = tmp_path / "wide.csv"
    wide.write_text("trial,open/ol_map,closed/cl_map\n0,0.3,0.1\n1,0.2,nan\n")
    with pytest.raises(ConfigError, match=r"error is nan at row 1 \(counted from 0 below the header\), column 'closed/cl_map'"):
        compare_file(wide, cfg)


def test_compare_reads_only_the_stats_section_and_bounds_its_bootstrap(tmp_path, capsys):
    from g2p.analysis.bootstrap import mean_diff, one_level
    from g2p.analysis.external import compare_config

    path = write_csv(tmp_path / "e.csv", errors(n=15, seed=2))
    # The pipeline ties stats.tests to the figures and claims; a file's comparison does not.
    assert cli_main(["compare", str(path), "stats.tests=[paired_t]", "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out
    assert "paired_t" in out and "anova" not in out
    for override, message in [("figures.dpi=3", r"g2p compare reads only the stats section; allowed: stats\.\* overrides"),
                              ("stats.n_boot=10", r"config key stats\.n_boot: 10; allowed: an integer >= 40"),
                              ("+stats.nboot=100", r"config key stats\.nboot is not a known key; allowed keys of stats "
                                                   r"for g2p compare: \['alpha', 'bootstrap_max_values', 'bootstrap_seed', "
                                                   r"'ci_level', 'labels', 'n_boot', 'pairs', 'tests', 'wilcoxon'\]"),
                              ("stats.n_boot=${nope}", r"config key stats\.n_boot: cannot be resolved"),
                              # what names the pipeline's metrics would change nothing here
                              ("stats.experiment=nosuch", r"stats\.experiment names what the statistics stage reads "
                                                          r"from the pipeline's metrics; g2p compare reads FILE instead"),
                              ("stats.metric=forward_travel", r"stats\.metric names what")]:
        with pytest.raises(ConfigError, match=message):
            compare_config([override])
        assert cli_main(["compare", str(path), override]) == 2
        assert "Traceback" not in capsys.readouterr().err
    # every stats key is either read or refused (a new key has to be decided on)
    from g2p.analysis.external import NOT_READ, READ
    assert sorted(READ + NOT_READ) == sorted(config.load([])["stats"])
    # alpha and the labels change the printout: the * and the legend
    assert cli_main(["compare", str(path), "stats.n_boot=200", "stats.alpha=1e-300",
                     "stats.labels.controller.closed=CL"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("errors in rad; * p < alpha = 1e-300") and not any("*" in ln for ln in out[4:])
    assert out[1] == "closed_loop_cl_map_vs_ol_map: A = CL + CL map, B = CL + OL map"
    # A bootstrap bigger than stats.bootstrap_max_values runs in batches, with the same draws, and says so.
    rng = np.random.default_rng(0)
    a, b = rng.random(300), rng.random(300)
    whole = one_level([a, b], mean_diff, 2000, 0.95, np.random.default_rng(5))
    assert one_level([a, b], mean_diff, 2000, 0.95, np.random.default_rng(5), max_values=600 * 7) == whole
    assert cli_main(["compare", str(path), "stats.n_boot=200", "stats.bootstrap_max_values=1000"]) == 0
    assert "15 trials x 200 resamples, in batches of 1,000 values" in capsys.readouterr().err


def test_the_usage_error_names_only_the_file_as_required(capsys):
    with pytest.raises(SystemExit) as stop:
        cli_main(["compare"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "the following arguments are required: file\n" in err and "[overrides ...]" in err, err


def test_a_pipeline_metrics_file_gives_the_statistics_stage_tests(cfg, tmp_path, capsys):
    """`g2p compare data/metrics/switched_maps.parquet`: the pipeline's own metrics file is read as
    the statistics stage reads it (its error column, every refinement, a diverged run left out of
    its pair), so every test statistic and p-value is the stage's; a file with several conditions
    or several learners per task, a unit other than rad and a damaged file are refused."""
    from test_stats import metrics_table, values

    from g2p.analysis import stats as st
    from g2p.artifacts import schema as S
    from g2p.artifacts.parquet import write_table

    vals = values(n_trials=12, n_ref=3)
    table = metrics_table(vals, diverged={("closed", "ol_map", 3, 4), ("open", "cl_map", 2, 7)})
    path = write_table(table, tmp_path / "switched_maps.parquet", {"g2p.config_hash": "x"})
    got = compare_file(path, cfg)
    assert "2 diverged run(s) left out" in capsys.readouterr().err
    want = st.pair_stats(table, st.load_settings(cfg), refinements=3)
    key = (S.PAIR_ID, S.REFINEMENT, S.TEST)
    stage = {tuple(r[k] for k in key): r for r in want.to_pylist()}
    assert len(stage) == got.num_rows == 2 * 3 * 3
    for r in got.to_pylist():
        s = stage[tuple(r[k] for k in key)]
        for k in (S.N_PAIRS, S.N_DROPPED, S.STATISTIC, S.P_VALUE, S.MEAN_A, S.MEAN_B, S.EFFECT_SIZE, S.LAST_REFINEMENT):
            assert r[k] == pytest.approx(s[k], rel=1e-12, nan_ok=True), (k, r, s)
    assert {(r[S.PAIR_ID], r[S.REFINEMENT]): r[S.N_DROPPED] for r in got.to_pylist()}[("closed_loop_cl_map_vs_ol_map", 3)] == 1

    two = pa.concat_tables([table, table.set_column(table.column_names.index(S.CONDITION), S.CONDITION,
                                                    pa.array(["babbling=300s"] * table.num_rows))])
    with pytest.raises(ConfigError, match=r"2 conditions \['babbling=300s', 'babbling=60s'\].*one error per task"):
        compare_file(write_table(two, tmp_path / "two.parquet", {}), cfg)
    learners = table.set_column(table.column_names.index(S.LEARNER), S.LEARNER, pa.array([0] * table.num_rows, pa.int32()))
    many = pa.concat_tables([learners, learners.set_column(learners.column_names.index(S.LEARNER), S.LEARNER,
                                                           pa.array([1] * table.num_rows, pa.int32()))])
    with pytest.raises(ConfigError, match=r"runs task 0 under 2 learners"):
        compare_file(write_table(many, tmp_path / "many.parquet", {}), cfg)
    with pytest.raises(ConfigError, match=r"--unit deg: .*metrics files, whose errors are in rad"):
        compare_file(path, cfg, unit="deg")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    (tmp_path / "bad.parquet").write_bytes(bytes(raw))
    with pytest.raises(ConfigError, match="bad.parquet"):
        compare_file(tmp_path / "bad.parquet", cfg)


def test_a_table_written_from_a_metrics_file_and_damaged_footers(cfg, tmp_path, capsys):
    """A table written from a metrics file (one refinement's rows: pyarrow keeps the footer's g2p
    metadata, whose integrity record its rows no longer match) is read as a metrics table of its
    own and said to be unverified, giving what the whole file gives at that refinement; a damaged
    file, wherever the flipped byte is (footer included), is a one-line refusal, never a traceback
    nor other numbers."""
    import pyarrow.compute as pc
    from test_stats import metrics_table, values

    from g2p.artifacts import schema as S
    from g2p.artifacts.parquet import write_table

    table = metrics_table(values(n_trials=8, n_ref=3))
    path = write_table(table, tmp_path / "switched_maps.parquet", {"g2p.config_hash": "x"})
    whole = {(r[S.PAIR_ID], r[S.TEST]): r[S.P_VALUE] for r in compare_file(path, cfg).to_pylist() if r[S.REFINEMENT] == 3}
    capsys.readouterr()
    pq.write_table(pq.read_table(path).filter(pc.equal(pq.read_table(path)[S.REFINEMENT], 3)), tmp_path / "last.parquet")
    last = compare_file(tmp_path / "last.parquet", cfg).to_pylist()
    assert "carries the integrity record of the pipeline metrics file it was written from" in capsys.readouterr().err
    assert {(r[S.PAIR_ID], r[S.TEST]): r[S.P_VALUE] for r in last} == pytest.approx(whole, rel=1e-12)
    raw = path.read_bytes()
    footer = len(raw) - int.from_bytes(raw[-8:-4], "little") - 8  # where the Parquet footer starts
    for pos in [*range(footer, len(raw), max(1, (len(raw) - footer) // 150)), *range(4, footer, footer // 50)]:
        for x in (0xFF, 0x01):
            bad = bytearray(raw)
            bad[pos] ^= x
            (tmp_path / "bad.parquet").write_bytes(bytes(bad))
            try:
                got = compare_file(tmp_path / "bad.parquet", cfg)
            except ConfigError as exc:
                assert "bad.parquet" in str(exc) and "\n" not in str(exc).strip(), exc
                continue
            got = {(r[S.PAIR_ID], r[S.REFINEMENT], r[S.TEST]): r[S.P_VALUE] for r in got.to_pylist()}
            want = {(r[S.PAIR_ID], r[S.REFINEMENT], r[S.TEST]): r[S.P_VALUE] for r in compare_file(path, cfg).to_pylist()}
            assert got == pytest.approx(want, rel=1e-12, nan_ok=True), pos  # read at all: the same numbers


def test_a_pair_without_the_files_last_refinement_says_so(cfg, tmp_path, capsys):
    rng = np.random.default_rng(0)
    rows = [["refinement", "trial", "controller", "map", "error"]]
    rows += [[r, t, c, m, float(rng.uniform(0.05, 0.3))] for r in (0, 1) for t in range(6) for c, m, _ in ROWS
             if not (r == 1 and c == "closed")]
    with open(tmp_path / "e.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    assert cli_main(["compare", str(tmp_path / "e.csv"), "stats.n_boot=200"]) == 0
    out = capsys.readouterr().out
    assert ("pair closed_loop_cl_map_vs_ol_map: no task has both its inputs at refinement 1, the file's last, so its "
            "last-refinement tests (and the published p beside them) are not computed; its last compared refinement "
            "is 0") in out, out
    assert "pair open_loop_ol_map_vs_cl_map: no task" not in out


@pytest.mark.parametrize("text, said", [
    ("trial;open/ol_map;closed/cl_map\n0;0.1;0.2\n", "its header 'trial;open/ol_map;closed/cl_map' is one column with semicolons"),
    ("trial\topen/ol_map\n0\t0.1\n", r"its header 'trial\topen/ol_map' is one column with tabs"),
])
def test_another_separator_is_named(cfg, tmp_path, text, said):
    (tmp_path / "e.csv").write_text(text)
    with pytest.raises(ConfigError, match=re.escape(said)):
        compare_file(tmp_path / "e.csv", cfg)


def test_a_parquet_file_with_a_column_twice_is_named(cfg, tmp_path):
    t = pa.Table.from_arrays([pa.array([0, 1]), pa.array([0.1, 0.2]), pa.array([0.1, 0.3])],
                             names=["trial", "open/ol_map", "open/ol_map"])
    pq.write_table(t, tmp_path / "dup.parquet")
    with pytest.raises(ConfigError, match=r"dup.parquet: columns \['open/ol_map'\] appear more than once; allowed: each "
                                          r"column once$"):
        compare_file(tmp_path / "dup.parquet", cfg)


def test_spreadsheet_exports_and_a_task_missing_from_both_inputs(cfg, tmp_path, capsys):
    """A spreadsheet's trailing empty rows are nothing; a task the file has but a pair lacks both
    inputs of counts as unpaired (as the statistics stage counts it); R's row-name column, a
    semicolon export with decimal commas, degrees read as rad and a --pair that is a configured
    pair are each said what they are."""
    errs = errors(n=10)
    wide = write_wide(tmp_path / "w.csv", errs, blank={(3, "closed", "cl_map"), (3, "closed", "ol_map")})
    wide.write_text(wide.read_text() + ",,,,\n,,,,\n")
    got = {(r[S_PAIR], r["test"]): r for r in compare_file(wide, cfg).to_pylist()}
    closed = got[("closed_loop_cl_map_vs_ol_map", "paired_t")]
    assert (closed["n"], closed["n_dropped"]) == (9, 1), closed  # trial 3 is in the file, without both inputs
    assert (got[("open_loop_ol_map_vs_cl_map", "paired_t")]["n"], got[("open_loop_ol_map_vs_cl_map", "paired_t")]["n_dropped"]) == (10, 0)
    (tmp_path / "r.csv").write_text('"","open/ol_map","closed/cl_map"\n"1",0.1,0.2\n')
    with pytest.raises(ConfigError, match=r"an unnamed column: the row names R's write.csv writes; name it trial"):
        compare_file(tmp_path / "r.csv", cfg)
    (tmp_path / "s.csv").write_text("trial;open/ol_map;closed/cl_map\n1;0,145281;0,2\n")
    with pytest.raises(ConfigError, match=r"has semicolons between columns; allowed: a CSV with commas between columns "
                                          r"and points as decimal marks"):
        compare_file(tmp_path / "s.csv", cfg)
    pq.write_table(pa.table({"open/ol_map": [0.1, float("nan")], "closed/cl_map": [0.2, 0.3]}), tmp_path / "n.parquet")
    with pytest.raises(ConfigError, match=r"error is nan at row 1 .*: a null in the wide layout, its row left out in the long one"):
        compare_file(tmp_path / "n.parquet", cfg)
    deg = {k: 1.5 + v for k, v in errs.items()}  # every error above 1 "rad" (degrees of small errors, say)
    compare_file(write_wide(tmp_path / "d.csv", deg), cfg)
    assert "every error is above 1 rad" in capsys.readouterr().err
    assert cli_main(["compare", str(wide), "--pair", "closed/cl_map", "closed/ol_map", "stats.n_boot=200"]) == 0
    anova = [ln for ln in capsys.readouterr().out.splitlines() if "anova_f_oneway" in ln]
    assert len(anova) == 1 and anova[0].startswith("closed_loop_cl_map_vs_ol_map") and "1.0234e-07" in anova[0], anova


S_PAIR = "pair_id"
