from g2p.analysis.tables import write_summary
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    write_summary(cfg, list(snakemake.input), snakemake.output[0])  # noqa: F821
