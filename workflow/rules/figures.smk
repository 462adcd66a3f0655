# Figures (PNG + PDF under reports/figures/), each drawn from the metrics stage's tables and,
# for sample runs and the posture, the raw frame logs: so they rebuild from the raw logs alone.
# A figure is a target only when a stage of this workflow makes the metrics it draws.

FIG = CFG["figures"]
FIG_DIR = "reports/figures"
FIG_SINGLE = FIG["experiments"]
FIG_SAMPLE_RUNS = list(FIG["sample_runs"])


def metrics_file(name):
    return f"data/metrics/{name}.parquet"


def has_metrics(name):
    """The experiment is configured and some stage (evaluate or refine) produces its metrics."""
    made = [metrics_file(e) for e in EVALUATION] + refine_targets()
    return name in CFG["experiment"] and metrics_file(name) in made


def figure_files(name):
    return [f"{FIG_DIR}/{name}.png", f"{FIG_DIR}/{name}.pdf"]


def sample_shard(name):
    """The raw shard holding the experiment's sample_trial."""
    trial = int(CFG["experiment"][name].get("sample_trial", 0))
    for i, trials in enumerate(g2p_spec.shards(CFG, name)):
        if trial in trials:
            return f"data/runs/{name}/shard_{i:03d}.parquet"
    raise ValueError(f"experiment.{name}.sample_trial={trial} is in no shard (trials: {CFG['experiment'][name]['trials']})")


def across_task_metrics():
    return [metrics_file(e) for e, _ in FIG["across_tasks"]["experiments"] if has_metrics(e)]


def across_task_refinement():
    name = FIG["across_tasks"]["refinement"]["experiment"]
    return [metrics_file(name)] if has_metrics(name) else []


def figure_targets():
    out = []
    for fig, name in FIG_SINGLE.items():
        if has_metrics(name):
            out += figure_files(fig)
    out += [f for e in FIG_SAMPLE_RUNS if has_metrics(e) for f in figure_files(f"sample_run_{e}")]
    if across_task_metrics() or across_task_refinement():
        out += figure_files("across_tasks")
    out += [f for e in FIG["refinement_curves"] if has_metrics(e) for f in figure_files(f"refinement_{e}")]
    out += [f for e in FIG["last_refinement_box"] if has_metrics(e) for f in figure_files(f"last_refinement_{e}")]
    return out


def fig_out(name, caption, label, group):
    """PNG and PDF of one figure, both in the report under Figures / `group`."""
    return {fmt: report(f"{FIG_DIR}/{name}.{fmt}", caption=f"../report/{caption}.rst", category="Figures",
                        subcategory=group, labels={"figure": label, "format": fmt.upper()})
            for fmt in ("png", "pdf")}


rule plot_error_vs_period:
    input:
        metrics=metrics_file(FIG_SINGLE["error_vs_period"]),
    output:
        **fig_out("error_vs_period", "fig_error_vs_period", "error vs cycle period (fig. 6)", "Evaluation"),
    log:
        "logs/plot_error_vs_period/error_vs_period.log",
    params:
        figure="error_vs_period",
        cfg=lambda w: params_of("figures", "reference", "plant", "task", experiment=FIG_SINGLE["error_vs_period"]),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_sample_run:
    input:
        raw=lambda w: sample_shard(w.experiment),
    output:
        **fig_out("sample_run_{experiment}", "fig_sample_run", "sample run: {experiment}", "Evaluation"),
    log:
        "logs/plot_sample_run/{experiment}.log",
    params:
        figure="sample_run",
        paper_figure=lambda w: FIG["sample_runs"][w.experiment]["paper_figure"],
        cfg=lambda w: params_of("figures", "plant", "task", experiment=w.experiment),
    wildcard_constraints:
        experiment="|".join(FIG_SAMPLE_RUNS) or "none",
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_across_tasks:
    input:
        metrics=across_task_metrics(),
        refinement=across_task_refinement(),
    output:
        **fig_out("across_tasks", "fig_across_tasks", "mean error across tasks (fig. 3)", "Evaluation"),
    log:
        "logs/plot_across_tasks/across_tasks.log",
    params:
        figure="across_tasks",
        cfg=lambda w: params_of("figures", "reference", "experiment"),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_error_vs_delay:
    input:
        metrics=metrics_file(FIG_SINGLE["error_vs_delay"]),
    output:
        **fig_out("error_vs_delay", "fig_error_vs_delay", "error vs feedback delay (fig. 10)", "Evaluation"),
    log:
        "logs/plot_error_vs_delay/error_vs_delay.log",
    params:
        figure="error_vs_delay",
        cfg=lambda w: params_of("figures", "plant", experiment=FIG_SINGLE["error_vs_delay"]),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_pi_sensitivity:
    input:
        metrics=metrics_file(FIG_SINGLE["pi_sensitivity"]),
    output:
        **fig_out("pi_sensitivity", "fig_pi_sensitivity", "PI gain sensitivity", "Evaluation"),
    log:
        "logs/plot_pi_sensitivity/pi_sensitivity.log",
    params:
        figure="pi_sensitivity",
        cfg=lambda w: params_of("figures", experiment=FIG_SINGLE["pi_sensitivity"]),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_posture:
    input:
        raw=sample_shard(FIG_SINGLE["posture"]) if FIG_SINGLE["posture"] in CFG["experiment"] else [],
    output:
        **fig_out("posture", "fig_posture", "posture under a weight", "Evaluation"),
    log:
        "logs/plot_posture/posture.log",
    params:
        figure="posture",
        cfg=lambda w: params_of("figures", "plant", experiment=FIG_SINGLE["posture"]),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_refinement_curves:
    input:
        metrics=metrics_file("{experiment}"),
    output:
        **fig_out("refinement_{experiment}", "fig_refinement", "error per refinement: {experiment}", "Refinement"),
    log:
        "logs/plot_refinement_curves/{experiment}.log",
    params:
        figure="refinement_curves",
        cfg=lambda w: params_of("figures", experiment=w.experiment),
    wildcard_constraints:
        experiment="|".join(FIG["refinement_curves"]) or "none",
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_babbling_duration:
    input:
        metrics=metrics_file(FIG_SINGLE["babbling_duration"]),
    output:
        **fig_out("babbling_duration", "fig_babbling_duration", "babbling duration", "Refinement"),
    log:
        "logs/plot_babbling_duration/babbling_duration.log",
    params:
        figure="babbling_duration",
        cfg=lambda w: params_of("figures", experiment=FIG_SINGLE["babbling_duration"]),
    threads: 1
    script:
        "../scripts/plot_figure.py"


rule plot_last_refinement_box:
    input:
        metrics=metrics_file("{experiment}"),
    output:
        **fig_out("last_refinement_{experiment}", "fig_last_refinement", "last refinement: {experiment}",
                  "Refinement"),
    log:
        "logs/plot_last_refinement_box/{experiment}.log",
    params:
        figure="last_refinement_box",
        cfg=lambda w: params_of("figures", experiment=w.experiment),
    wildcard_constraints:
        experiment="|".join(FIG["last_refinement_box"]) or "none",
    threads: 1
    script:
        "../scripts/plot_figure.py"
