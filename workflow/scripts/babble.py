from g2p.experiments.maps import run_babble
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    w = snakemake.wildcards  # noqa: F821
    run_babble(cfg, float(w.duration), int(w.seed), w.inertia, snakemake.output[0])  # noqa: F821
