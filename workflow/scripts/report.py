from g2p.pipeline import job
from g2p.report.build import write_report_job

with job(snakemake) as cfg:  # noqa: F821
    write_report_job(cfg, ".", snakemake.output[0])  # noqa: F821
