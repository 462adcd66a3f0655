# Open- and closed-loop evaluation, sharded; metrics from the raw logs alone; summary table.


rule evaluate:
    input:
        maps=shard_maps,
        sources=lambda w: [p for ps in shard_sources(w).values() for p in ps],
    output:
        g2p_paths.run_shard("{experiment}", "{shard}"),
    benchmark:
        "benchmarks/evaluate/{experiment}_shard_{shard}.tsv"
    log:
        "logs/evaluate/{experiment}_shard_{shard}.log",
    params:
        cfg=lambda w: params_of("seed", "plant", "controller", "task", "pipeline", "main_map", experiment=w.experiment),
        # experiment -> how many of input.sources are its shards (the paths come from input, which a
        # module's prefix rewrites; params it would not)
        sources=lambda w: {src: len(ps) for src, ps in shard_sources(w).items()},
    wildcard_constraints:
        experiment="|".join(EVALUATION) or "none",
        shard=r"\d+",
    threads: 1
    resources:
        mem_mb=lambda w: g2p_spec.evaluate_mem_mb(CFG, w.experiment, int(w.shard)),  # grows with its steps
        runtime=job_resources("evaluate")["runtime"],
    script:
        "../scripts/evaluate.py"


rule compute_metrics:
    input:
        shards=shard_files,
        # the other experiments' shards holding the runs these share (read from there)
        shared=lambda w: with_sources(w.experiment, range(n_shards(w.experiment)))[n_shards(w.experiment):],
    wildcard_constraints:
        experiment="|".join(EXPERIMENTS),
    output:
        g2p_paths.metrics("{experiment}"),
    benchmark:
        "benchmarks/compute_metrics/{experiment}.tsv"
    log:
        "logs/compute_metrics/{experiment}.log",
    params:
        cfg=lambda w: params_of("seed", "plant", "controller", "task", experiment=w.experiment),
    threads: 1
    resources:
        **job_resources("compute_metrics"),
    script:
        "../scripts/compute_metrics.py"


rule summary_table:
    input:
        [g2p_paths.metrics(e) for e in EXPERIMENTS],
    output:
        report(g2p_paths.SUMMARY_MD, caption="../report/summary.rst", category="Tables"),
    log:
        "logs/summary_table/summary.log",
    params:
        cfg=lambda w: params_of("experiment", "report", "seed", "plant"),
    threads: 1
    resources:
        **job_resources("summary_table"),
    script:
        "../scripts/summary_table.py"
