from g2p.pipeline import job
from g2p.report.robustness import write_seed_claims

with job(snakemake) as cfg:  # noqa: F821
    write_seed_claims(cfg["root"], cfg["robustness_seed"], snakemake.output[0],  # noqa: F821
                      overrides=cfg["overrides"], targets=cfg["targets"])
