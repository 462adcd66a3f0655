# Babbling and map training.


rule babble:
    output:
        "data/babbling/babble_{duration}s_seed{seed}.parquet",
    benchmark:
        "benchmarks/babble/babble_{duration}s_seed{seed}.tsv"
    log:
        "logs/babble/babble_{duration}s_seed{seed}.log",
    params:
        cfg=lambda w: params_of("seed", "plant", "babbling"),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/babble.py"


rule train_map:
    input:
        babbling="data/babbling/babble_{duration}s_seed{seed}.parquet",
    output:
        "data/maps/map_{duration}s_seed{seed}.safetensors",
    benchmark:
        "benchmarks/train_map/map_{duration}s_seed{seed}.tsv"
    log:
        "logs/train_map/map_{duration}s_seed{seed}.log",
    params:
        cfg=lambda w: params_of("seed", "map"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/train_map.py"
