# Learning from each experience: refinement studies (experiments 6, 7, 9, 10).


rule refine:
    output:
        runs=g2p_paths.run_shard("{experiment}", "{shard}"),
        loss=g2p_paths.loss_shard("{experiment}", "{shard}"),
    benchmark:
        "benchmarks/refine/{experiment}_shard_{shard}.tsv"
    log:
        "logs/refine/{experiment}_shard_{shard}.log",
    # Longest jobs first: a refine job runs 2-5 min, an evaluate job at most 1.5. Started after the
    # evaluate jobs, the last refine job ran alone for 270 s of a 23 min run (one core idle).
    priority: 10
    params:
        cfg=lambda w: params_of(
            "seed", "plant", "controller", "task", "pipeline", "babbling", "map", "refinement", experiment=w.experiment
        ),
    wildcard_constraints:
        experiment="|".join(REFINEMENT) or "none",
        shard=r"\d+",
    threads: 1
    resources:
        **job_resources("refine"),
    script:
        "../scripts/refine.py"
