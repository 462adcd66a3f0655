from g2p.experiments.evaluate import run_evaluate
from g2p.experiments.spec import shards
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    name = cfg["experiment_name"]
    shard = shards(cfg, name)[int(snakemake.wildcards.shard)]  # noqa: F821
    paths, sources = list(snakemake.input.sources), {}  # noqa: F821
    for src, n in snakemake.params.sources.items():  # noqa: F821
        sources[src], paths = paths[:n], paths[n:]
    run_evaluate(cfg, name, list(shard.learners), list(shard.trials), list(snakemake.input.maps),  # noqa: F821
                 snakemake.output[0], sources=sources)  # noqa: F821
