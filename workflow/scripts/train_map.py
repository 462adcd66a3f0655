from g2p.experiments.maps import run_train_maps
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    run_train_maps(cfg, list(snakemake.input.babbling), list(snakemake.params.seed_keys),  # noqa: F821
                   list(snakemake.output))  # noqa: F821
