# Babbling and map training: one job per learner (babbling duration, seed key, link inertia).


rule babble:
    output:
        g2p_paths.babbling("{duration}", "{seed}", "{inertia}"),
    benchmark:
        "benchmarks/babble/babble_{duration}s_{inertia}_seed{seed}.tsv"
    log:
        "logs/babble/babble_{duration}s_{inertia}_seed{seed}.log",
    params:
        cfg=lambda w: params_of("seed", "plant", "babbling"),
    wildcard_constraints:
        inertia="|".join(LINK_INERTIA),
        seed=r"\d+",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/babble.py"


rule train_map:
    input:
        babbling=g2p_paths.babbling("{duration}", "{seed}", "{inertia}"),
    output:
        g2p_paths.inverse_map("{duration}", "{seed}", "{inertia}"),
    benchmark:
        "benchmarks/train_map/map_{duration}s_{inertia}_seed{seed}.tsv"
    log:
        "logs/train_map/map_{duration}s_{inertia}_seed{seed}.log",
    params:
        cfg=lambda w: params_of("seed", "map"),
    wildcard_constraints:
        inertia="|".join(LINK_INERTIA),
        seed=r"\d+",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/train_map.py"
