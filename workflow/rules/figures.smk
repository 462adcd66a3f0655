# Figures (PNG + PDF under reports/figures/), each drawn from the metrics stage's tables and,
# for sample runs and the posture, the raw frame logs: so they rebuild from the raw logs alone.
# One rule over a {figure} wildcard; FIGURES below is the table of figure -> what draws it.
# A figure is a target only when a stage of this workflow makes the metrics it draws.
from dataclasses import dataclass, field

from g2p import paths as g2p_paths
from g2p.figures.render import JobConfig

FIG = CFG["figures"]
FIG_SINGLE = FIG["experiments"]
FIG_SAMPLE_RUNS = list(FIG["sample_runs"])


def metrics_file(name):
    return g2p_paths.metrics(name)


def has_metrics(name):
    """The experiment is configured and some stage (evaluate or refine) produces its metrics."""
    made = [metrics_file(e) for e in EVALUATION] + refine_targets()
    return name in CFG["experiment"] and metrics_file(name) in made


def figure_files(name):
    return [g2p_paths.figure(name, fmt) for fmt in ("png", "pdf")]


def sample_shard(name):
    """The raw shard holding the experiment's sample_trial (of learner figures.sample_learner)."""
    trial = int(CFG["experiment"][name].get("sample_trial", 0))
    return g2p_paths.run_shard(name, g2p_spec.shard_of(CFG, name, trial, int(FIG["sample_learner"])))


@dataclass
class Figure:
    """One figure: the g2p.figures function that draws it (`kind`), the experiments whose metrics
    it needs (it is made when any of them is), its inputs (name -> function giving the files),
    the config sections it reads, and its label and group in the HTML report."""

    kind: str
    label: str
    group: str
    needs: list
    inputs: dict
    sections: tuple = ()
    experiment: str = ""
    paper_figure: str = ""


def _metrics_of(names):
    return lambda: [metrics_file(e) for e in names if has_metrics(e)]


def _figure_table():
    t = {}
    single = {"error_vs_period": ("error vs cycle period (fig. 6)", ("reference", "plant", "task")),
              "error_vs_delay": ("error vs feedback delay (fig. 10)", ("plant",)),
              "pi_sensitivity": ("PI gain sensitivity", ()),
              "babbling_duration": ("babbling duration", ())}
    for kind, (label, sections) in single.items():
        e = FIG_SINGLE[kind]
        group = "Refinement" if kind == "babbling_duration" else "Evaluation"
        t[kind] = Figure(kind, label, group, [e], {"metrics": (lambda e=e: metrics_file(e))}, sections, e)
    e = FIG_SINGLE["posture"]
    t["posture"] = Figure("posture", "posture under a weight", "Evaluation", [e], {"raw": lambda e=e: sample_shard(e)},
                          ("plant", "task"), e)
    for e, spec in FIG["sample_runs"].items():
        t[f"sample_run_{e}"] = Figure("sample_run", f"sample run: {e}", "Evaluation", [e],
                                      {"raw": lambda e=e: sample_shard(e)}, ("plant", "task"), e,
                                      str(spec["paper_figure"]))
    tasks = [e for e, _ in FIG["across_tasks"]["experiments"]]
    ref = FIG["across_tasks"]["refinement"]["experiment"]
    t["across_tasks"] = Figure("across_tasks", "mean error across tasks (fig. 3)", "Evaluation", tasks + [ref],
                               {"metrics": _metrics_of(tasks), "refinement": _metrics_of([ref])},
                               ("reference", "experiment"))
    pop = [e for e, _ in FIG["learners"]["experiments"]]
    t["learners"] = Figure("learners", "population of learners", "Evaluation", pop, {"metrics": _metrics_of(pop)},
                           ("reference", "experiment", "seed"))
    for e in FIG["refinement_curves"]:
        t[f"refinement_{e}"] = Figure("refinement_curves", f"error per refinement: {e}", "Refinement", [e],
                                      {"metrics": lambda e=e: metrics_file(e)}, (), e)
    for e in FIG["last_refinement_box"]:
        tested = e == STATS_EXPERIMENT
        inputs = {"metrics": lambda e=e: metrics_file(e)}
        if tested:  # the statistics stage's p-values on the figure
            inputs["stats"] = lambda: [g2p_paths.stats(STATS_EXPERIMENT)] if stats_targets() else []
        t[f"last_refinement_{e}"] = Figure("last_refinement_box", f"last refinement: {e}", "Refinement", [e],
                                           inputs, ("stats",) if tested else (), e)
    return t


FIGURES = _figure_table()


def figure_targets():
    return [f for name, fig in FIGURES.items() if any(has_metrics(e) for e in fig.needs) for f in figure_files(name)]


def figure_inputs(wildcards):
    return {k: f() for k, f in FIGURES[wildcards.figure].inputs.items()}


def figure_config(wildcards):
    """The config sections the figure reads: compared in full for reruns, shown in the HTML
    report's job-parameters panel as their names and a hash (g2p.figures.render.JobConfig)."""
    fig = FIGURES[wildcards.figure]
    return JobConfig.of(CFG, ("figures", "palette", *fig.sections), fig.experiment)


rule plot_figure:
    input:
        unpack(figure_inputs),
    output:
        **{fmt: report(g2p_paths.figure("{figure}", fmt), caption="../report/figure.rst", category="Figures",
                       subcategory=lambda w: FIGURES[w.figure].group,
                       labels=lambda w, fmt=fmt: {"figure": FIGURES[w.figure].label, "format": fmt.upper()})
           for fmt in ("png", "pdf")},
    log:
        "logs/plot_figure/{figure}.log",
    params:
        figure=lambda w: FIGURES[w.figure].kind,
        experiment=lambda w: FIGURES[w.figure].experiment,
        paper_figure=lambda w: FIGURES[w.figure].paper_figure,
        config=figure_config,
    wildcard_constraints:
        figure="|".join(FIGURES),
    threads: 1
    script:
        "../scripts/plot_figure.py"
