# Rerun recordings rebuilt from the Parquet artifacts after the runs (g2p.record): per experiment a
# sample run (a learning study's across every refinement) and a summary; the sample learner's
# babbling and the main maps' training. The set is chosen in conf/record/default.yaml.
from g2p.record import settings as g2p_record

RECORD_SAMPLE = g2p_record.sample_set(CFG)  # a bad record config fails here, before any job
# Experiments whose logs some rule of this workflow produces.
RECORDABLE = set(EVALUATION) | set(REFINEMENT)
MAIN_DURATION = float(CFG["main_map"]["babbling_duration"])
MAIN_INERTIA = g2p_spec.link_inertia(CFG)
SAMPLE_LEARNER = g2p_record.sample_learner(CFG)


def record_targets():
    runs = [g2p_paths.recording_run(e, t) for e, t, _ in RECORD_SAMPLE.runs if e in RECORDABLE]
    runs += [g2p_paths.recording_summary(e) for e in RECORD_SAMPLE.summaries if e in RECORDABLE]
    key = g2p_spec.main_seed_key(CFG, SAMPLE_LEARNER)
    return runs + [g2p_paths.recording_babbling(MAIN_DURATION, key, MAIN_INERTIA),
                   g2p_paths.recording_training(MAIN_DURATION, MAIN_INERTIA)]


def record_inputs(wildcards):
    """The raw-log shard holding the sample learner's trial, and a learning study's loss shards."""
    e, trial = wildcards.experiment, int(wildcards.trial)
    shard = g2p_spec.shard_of(CFG, e, trial, SAMPLE_LEARNER)
    out = {"runs": g2p_paths.run_shard(e, shard)}
    if CFG["experiment"][e]["kind"] == "refinement":
        out["loss"] = g2p_paths.loss_shard(e, shard)
    return out


def drawing_params():
    """The record settings a recording's content depends on: not which runs are sampled, nor
    how the viewer is served, so changing those reruns nothing."""
    return {k: v for k, v in CFG["record"].items() if k not in ("sample", "view")}


def sample_refinements(experiment):
    """Refinements a run recording plays: the sample's for learning studies, None (all) otherwise."""
    if CFG["experiment"][experiment]["kind"] != "refinement":
        return None
    return list(g2p_record.sample_refinements(CFG, experiment))


def main_learner_files(kind):
    keys = [g2p_spec.main_seed_key(CFG, m) for m in g2p_spec.learners(CFG)]
    return [getattr(g2p_paths, kind)(MAIN_DURATION, k, MAIN_INERTIA) for k in keys]


rule record_run:
    input:
        unpack(record_inputs),
    output:
        report(g2p_paths.recording_run("{experiment}", "{trial}"), caption="../report/recording.rst", category="Recordings"),
    log:
        "logs/record_run/{experiment}_trial_{trial}.log",
    params:
        cfg=lambda w: params_of("plant", "palette", "main_map", experiment=w.experiment, record=drawing_params(),
                                refinements=sample_refinements(w.experiment), learner=SAMPLE_LEARNER,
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
        g2p_paths.metrics("{experiment}"),
    output:
        report(g2p_paths.recording_summary("{experiment}"), caption="../report/recording.rst", category="Recordings"),
    log:
        "logs/record_summary/{experiment}.log",
    params:
        cfg=lambda w: params_of("palette", experiment=w.experiment, record=drawing_params()),
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/record_summary.py"


rule record_babbling:
    input:
        g2p_paths.babbling("{duration}", "{seed}", "{inertia}"),
    output:
        report(g2p_paths.recording_babbling("{duration}", "{seed}", "{inertia}"), caption="../report/recording.rst", category="Recordings"),
    log:
        "logs/record_babbling/babble_{duration}s_{inertia}_seed{seed}.log",
    params:
        cfg=lambda w: params_of("plant", "babbling", "task", "palette", record=drawing_params()),
    wildcard_constraints:
        inertia="|".join(LINK_INERTIA),
        seed=r"\d+",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/record_babbling.py"


rule record_training:
    input:
        maps=main_learner_files("inverse_map"),
        babbling=main_learner_files("babbling"),
    output:
        report(g2p_paths.recording_training(MAIN_DURATION, MAIN_INERTIA), caption="../report/recording.rst", category="Recordings"),
    log:
        "logs/record_training/maps.log",
    params:
        cfg=lambda w: params_of("palette", record=drawing_params()),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/record_training.py"
