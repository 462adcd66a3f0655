# Statistics: paired tests of experiment 10 (switched maps) per refinement, to Parquet and Markdown.

STATS_EXPERIMENT = CFG["stats"]["experiment"]


def stats_targets():
    if STATS_EXPERIMENT not in CFG["experiment"]:
        return []
    return [f"data/stats/{STATS_EXPERIMENT}.parquet", "reports/stats.md"]


rule statistics:
    input:
        metrics=f"data/metrics/{STATS_EXPERIMENT}.parquet",
    output:
        table=f"data/stats/{STATS_EXPERIMENT}.parquet",
        report=report("reports/stats.md", caption="../report/stats.rst", category="Statistical tests"),
    log:
        "logs/statistics/statistics.log",
    params:
        cfg=lambda w: params_of("stats", experiment=STATS_EXPERIMENT),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/statistics.py"
