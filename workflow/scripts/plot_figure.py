from g2p.config import import_task_modules
from g2p.figures import plot
from g2p.pipeline import job

with job(snakemake):  # noqa: F821  (logs; the config comes in params.config, a JobConfig)
    cfg = dict(snakemake.params.config)  # noqa: F821
    import_task_modules(cfg)
    inputs = dict(snakemake.input.items())  # noqa: F821
    plot(snakemake.params.figure, cfg, inputs, list(snakemake.output))  # noqa: F821
