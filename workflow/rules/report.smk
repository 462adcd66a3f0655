# The reproduction report (g2p.report): every claim of the paper checked against this run's
# metrics, side by side with the published numbers, with provenance; and, apart from `all`,
# `snakemake robustness`: the study repeated per seed (conf/report/claims.yaml), each seed's jobs in this DAG.


rule calibrate:
    output:
        g2p_paths.CALIBRATION,
    log:
        "logs/calibrate/calibrate.log",
    priority: 50  # first, so it measures the machine as the study's jobs find it
    params:
        cfg=lambda w: params_of("seed", "plant", "babbling", "calibration"),
    threads: 1
    resources:
        **job_resources("calibrate"),
    script:
        "../scripts/calibrate.py"


rule write_report:
    input:
        snapshot=g2p_paths.CONFIG_SNAPSHOT,
        calibration=g2p_paths.CALIBRATION,
        metrics=[g2p_paths.metrics(e) for e in EVALUATION] + refine_targets(),
        stats=stats_targets(),
        figures=figure_targets(),
        raw=g2p_report.raw_inputs(CFG, REPORT),
    output:
        report(g2p_paths.REPORT_MD, caption="../report/report.rst", category="Report"),
    log:
        "logs/write_report/report.log",
    params:
        # The snapshot (rule config_snapshot) is an input; these sections make a change of
        # thresholds rerun the report.
        cfg=lambda w: params_of("report", "reference", "stats", "experiment", "plant", "task", "seed"),
    threads: 1
    resources:
        **job_resources("write_report"),
    script:
        "../scripts/report.py"


rule seed_claims:
    input:
        lambda w: seed_claim_inputs(int(w.seed)),
    output:
        g2p_paths.robustness_claims("{seed}"),
    log:
        "logs/seed_claims/seed_{seed}.log",
    params:
        cfg=lambda w: params_of("report", robustness_seed=int(w.seed), overrides=list(config.get("overrides", [])),
                                root=g2p_robustness.seed_root(CFG, int(w.seed)), targets=g2p_robustness.seed_targets(CFG)),
    wildcard_constraints:
        seed=r"\d+",
    threads: 1
    resources:
        **job_resources("seed_claims"),
    script:
        "../scripts/seed_claims.py"


rule summarize_robustness:
    input:
        [g2p_paths.robustness_claims(s) for s in REPORT.seeds],
    output:
        report(g2p_paths.ROBUSTNESS_MD, caption="../report/robustness.rst", category="Report"),
    log:
        "logs/summarize_robustness/robustness.log",
    params:
        cfg=lambda w: params_of("report", "stats", overrides=list(config.get("overrides", []))),
    threads: 1
    resources:
        **job_resources("summarize_robustness"),
    script:
        "../scripts/report_robustness.py"


rule robustness:
    input:
        g2p_paths.ROBUSTNESS_MD,


# Each seed but the config's own is this workflow again, as a module with the user's overrides plus
# seed=<s> under data/robustness/seed_<s>: its jobs join this DAG (rules robustness_seed_<s>_*).
if not config.get(g2p_robustness.MEMBER_KEY):
    for _seed in g2p_robustness.module_seeds(CFG, REPORT.seeds):
        _module = g2p_robustness.module_name(_seed)
        workflow.module(_module, snakefile=workflow.main_snakefile, config=g2p_robustness.module_config(config, _seed),
                        prefix=g2p_robustness.seed_root(CFG, _seed))
        workflow.userule(rules=("*",), from_module=_module, exclude_rules=("all",), name_modifier=f"{_module}_*",
                         lineno=0)(lambda: None)
