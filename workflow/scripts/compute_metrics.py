from g2p.analysis.tables import write_metrics
from g2p.pipeline import job

with job(snakemake):  # noqa: F821
    write_metrics(list(snakemake.input), snakemake.output[0])  # noqa: F821
