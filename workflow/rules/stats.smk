# Statistics: paired tests of experiment 10 (switched maps) per refinement, to Parquet and Markdown.


rule statistics:
    input:
        metrics=g2p_paths.metrics(STATS_EXPERIMENT),
    output:
        table=g2p_paths.stats(STATS_EXPERIMENT),
        report=report(g2p_paths.STATS_MD, caption="../report/stats.rst", category="Statistical tests"),
    log:
        "logs/statistics/statistics.log",
    params:
        cfg=lambda w: params_of("stats", experiment=STATS_EXPERIMENT),
    threads: 1
    resources:
        **job_resources("statistics"),
    script:
        "../scripts/statistics.py"
