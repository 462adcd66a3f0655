from g2p.pipeline import job
from g2p.report.robustness import write_robustness

with job(snakemake) as cfg:  # noqa: F821
    write_robustness(cfg, list(snakemake.input), snakemake.output[0], overrides=cfg["overrides"])  # noqa: F821
