from g2p.experiments.maps import run_babble
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    for key, out in zip(snakemake.params.seed_keys, snakemake.output, strict=True):  # noqa: F821
        run_babble(cfg, float(snakemake.params.duration), int(key), snakemake.wildcards.inertia, out)  # noqa: F821
