# Open- and closed-loop evaluation, sharded; metrics from the raw logs alone; summary table.


rule evaluate:
    input:
        map=f"data/maps/map_{MAIN_DURATION:g}s_seed{MAIN_SEED}.safetensors",
    output:
        "data/runs/{experiment}/shard_{shard}.parquet",
    benchmark:
        "benchmarks/evaluate/{experiment}_shard_{shard}.tsv"
    log:
        "logs/evaluate/{experiment}_shard_{shard}.log",
    params:
        cfg=lambda w: params_of("seed", "plant", "controller", "task", "pipeline", experiment=w.experiment),
    wildcard_constraints:
        experiment="|".join(EVALUATION) or "none",
        shard=r"\d+",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/evaluate.py"


rule compute_metrics:
    input:
        shard_files,
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
    output:
        "data/metrics/{experiment}.parquet",
    benchmark:
        "benchmarks/compute_metrics/{experiment}.tsv"
    log:
        "logs/compute_metrics/{experiment}.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    script:
        "../scripts/compute_metrics.py"


rule summary_table:
    input:
        expand("data/metrics/{experiment}.parquet", experiment=EXPERIMENTS),
    output:
        report("reports/summary.md", caption="../report/summary.rst", category="Tables"),
    log:
        "logs/summary_table/summary.log",
    params:
        cfg=lambda w: params_of("experiment"),
    threads: 1
    script:
        "../scripts/summary_table.py"
