from g2p.analysis.tables import write_metrics
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    write_metrics(list(snakemake.input.shards), snakemake.output[0], cfg, cfg["experiment_name"])  # noqa: F821
