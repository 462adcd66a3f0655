# Rerun recordings rebuilt from the Parquet logs after the runs (g2p.record): a sample run per
# experiment and a summary per experiment, chosen in conf/record/default.yaml.
from g2p.record import settings as g2p_record

RECORD_SAMPLE = g2p_record.sample_set(CFG)  # a bad record config fails here, before any job
# Experiments whose logs some rule of this workflow produces.
RECORDABLE = set(EVALUATION) | {Path(p).stem for p in refine_targets()}


def record_targets():
    runs = [str(g2p_record.run_path(e, t)) for e, t, _ in RECORD_SAMPLE.runs if e in RECORDABLE]
    return runs + [str(g2p_record.summary_path(e)) for e in RECORD_SAMPLE.summaries if e in RECORDABLE]


def trial_shard(wildcards):
    """The one raw-log shard that holds the trial."""
    for i, trials in enumerate(g2p_spec.shards(CFG, wildcards.experiment)):
        if int(wildcards.trial) in trials:
            return f"data/runs/{wildcards.experiment}/shard_{i:03d}.parquet"
    raise ValueError(f"trial {wildcards.trial} is not a trial of experiment {wildcards.experiment}")


def drawing_params():
    """The record settings a recording's content depends on: not which runs are sampled, nor
    how the viewer is served, so changing those reruns nothing."""
    return {k: v for k, v in CFG["record"].items() if k not in ("sample", "view")}


def sample_refinements(experiment):
    """Refinements a run recording plays: the sample's for learning studies, None (all) otherwise."""
    if CFG["experiment"][experiment]["kind"] != "refinement":
        return None
    return list(g2p_record.sample_refinements(CFG, experiment))


rule record_run:
    input:
        trial_shard,
    output:
        "reports/recordings/{experiment}/trial_{trial}.rrd",
    log:
        "logs/record_run/{experiment}_trial_{trial}.log",
    params:
        cfg=lambda w: params_of("plant", experiment=w.experiment, record=drawing_params(),
                                refinements=sample_refinements(w.experiment),
                                diverged=CFG["record"]["sample"]["diverged"]),
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
        trial=r"\d+",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/record_run.py"


rule record_summary:
    input:
        "data/metrics/{experiment}.parquet",
    output:
        "reports/recordings/{experiment}/summary.rrd",
    log:
        "logs/record_summary/{experiment}.log",
    params:
        cfg=lambda w: params_of(experiment=w.experiment, record=drawing_params()),
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/record_summary.py"
