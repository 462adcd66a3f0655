from g2p.experiments.refine import run_refinement
from g2p.experiments.spec import shards
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    name = cfg["experiment_name"]
    trials = shards(cfg, name)[int(snakemake.wildcards.shard)].trials  # noqa: F821
    run_refinement(cfg, name, list(trials), snakemake.output.runs, snakemake.output.loss)  # noqa: F821
