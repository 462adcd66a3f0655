from g2p.experiments.maps import run_babble
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    run_babble(cfg, float(snakemake.wildcards.duration), int(snakemake.wildcards.seed), snakemake.output[0])  # noqa: F821
