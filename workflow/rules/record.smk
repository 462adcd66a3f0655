# Rerun recordings rebuilt from the Parquet artifacts after the runs (g2p.record): per experiment a
# sample run (a learning study's across every refinement) and a summary; the sample learner's
# babbling and the main maps' training. The set is chosen in conf/record/default.yaml.


rule record_run:
    input:
        unpack(record_inputs),
    output:
        report(g2p_paths.recording_run("{experiment}", "{trial}"), caption="../report/recording.rst", category="Recordings"),
        g2p_paths.recording_digest(g2p_paths.recording_run("{experiment}", "{trial}")),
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
        **job_resources("record_run"),
    script:
        "../scripts/record_run.py"


rule record_summary:
    input:
        g2p_paths.metrics("{experiment}"),
    output:
        report(g2p_paths.recording_summary("{experiment}"), caption="../report/recording.rst", category="Recordings"),
        g2p_paths.recording_digest(g2p_paths.recording_summary("{experiment}")),
    log:
        "logs/record_summary/{experiment}.log",
    params:
        cfg=lambda w: params_of("palette", experiment=w.experiment, record=drawing_params()),
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
    threads: 1
    resources:
        **job_resources("record_summary"),
    script:
        "../scripts/record_summary.py"


rule record_babbling:
    input:
        g2p_paths.babbling("{duration}", "{seed}", "{inertia}"),
    output:
        report(g2p_paths.recording_babbling("{duration}", "{seed}", "{inertia}"), caption="../report/recording.rst", category="Recordings"),
        g2p_paths.recording_digest(g2p_paths.recording_babbling("{duration}", "{seed}", "{inertia}")),
    log:
        "logs/record_babbling/babble_{duration}s_{inertia}_seed{seed}.log",
    params:
        # of the tasks, only the one whose region the coverage view outlines: editing another reruns nothing
        cfg=lambda w: params_of("plant", "babbling", "palette", record=drawing_params(), task=region_task()),
    wildcard_constraints:
        inertia="|".join(LINK_INERTIA),
        seed=r"\d+",
    threads: 1
    resources:
        **job_resources("record_babbling"),
    script:
        "../scripts/record_babbling.py"


rule record_training:
    input:
        maps=main_learner_files("inverse_map"),
        babbling=main_learner_files("babbling"),
    output:
        report(g2p_paths.recording_training(MAIN_DURATION, MAIN_INERTIA), caption="../report/recording.rst", category="Recordings"),
        g2p_paths.recording_digest(g2p_paths.recording_training(MAIN_DURATION, MAIN_INERTIA)),
    log:
        "logs/record_training/maps.log",
    params:
        cfg=lambda w: params_of("palette", record=drawing_params()),
    threads: 1
    resources:
        **job_resources("record_training"),
    script:
        "../scripts/record_training.py"
