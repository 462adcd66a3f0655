from g2p.analysis.stats_report import write_stats
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    write_stats(cfg, snakemake.input.metrics, snakemake.output.table, snakemake.output.report)  # noqa: F821
