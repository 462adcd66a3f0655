from g2p.pipeline import job
from g2p.record import record_summary

with job(snakemake) as cfg:  # noqa: F821
    out = record_summary(cfg, snakemake.input[0], cfg["experiment_name"], snakemake.output[0])  # noqa: F821
    print(f"{out}: {out.stat().st_size} bytes")
