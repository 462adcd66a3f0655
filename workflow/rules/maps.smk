# Babbling and map training of the main learners: per group of learners (`spec.map_jobs`,
# pipeline.maps_per_job of them) and link inertia, one babble job (each learner's own babbling)
# and one train_map job (their maps fitted as one batched computation, bit for bit each fitted
# alone). A rule per group, since a file's path names its learner, not its group. On a cluster
# the two run as one submission (group LEARN_GROUP; a local run ignores groups).
LEARN_GROUP = "learn"

for _g, _group in enumerate(g2p_spec.map_jobs(CFG)):
    _keys = [g2p_spec.main_seed_key(CFG, m) for m in _group]
    _seeds = f"{MAIN_DURATION:g}s_{{inertia}}_seed{_keys[0]}" + (f"-{_keys[-1]}" if len(_keys) > 1 else "")

    rule:
        name:
            f"babble_{_g}"
        output:
            [g2p_spec.main_babbling_path(CFG, m, "{inertia}") for m in _group],
        benchmark:
            f"benchmarks/babble/babble_{_seeds}.tsv"
        log:
            f"logs/babble/babble_{_seeds}.log",
        params:
            cfg=lambda w: params_of("seed", "plant", "babbling"),
            duration=MAIN_DURATION,
            seed_keys=_keys,
        wildcard_constraints:
            inertia="|".join(LINK_INERTIA),
        group:
            LEARN_GROUP
        threads: 1
        resources:  # grow with the group (conf/resources)
            **job_resources("babble", learners=len(_group)),
        script:
            "../scripts/babble.py"

    rule:
        name:
            f"train_map_{_g}"
        input:
            babbling=[g2p_spec.main_babbling_path(CFG, m, "{inertia}") for m in _group],
        output:
            [g2p_spec.main_map_path(CFG, m, "{inertia}") for m in _group],
        benchmark:
            f"benchmarks/train_map/map_{_seeds}.tsv"
        log:
            f"logs/train_map/map_{_seeds}.log",
        params:
            cfg=lambda w: params_of("seed", "map"),
            seed_keys=_keys,
        wildcard_constraints:
            inertia="|".join(LINK_INERTIA),
        group:
            LEARN_GROUP
        threads: 1
        resources:
            **job_resources("train_map", learners=len(_group)),
        script:
            "../scripts/train_map.py"
