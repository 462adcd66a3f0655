from g2p.figures import plot
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    inputs = dict(snakemake.input.items())  # noqa: F821
    plot(snakemake.params.figure, cfg, inputs, list(snakemake.output))  # noqa: F821
