from g2p.experiments.maps import run_train_map
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    run_train_map(cfg, snakemake.input.babbling, int(snakemake.wildcards.seed), snakemake.output[0])  # noqa: F821
