from g2p.experiments.evaluate import run_evaluate
from g2p.experiments.spec import shards
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    name = cfg["experiment_name"]
    shard = shards(cfg, name)[int(snakemake.wildcards.shard)]  # noqa: F821
    run_evaluate(cfg, name, list(shard.learners), list(shard.trials), list(snakemake.input.maps),  # noqa: F821
                 snakemake.output[0])  # noqa: F821
