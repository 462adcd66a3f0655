# Figures (PNG + PDF under reports/figures/), each drawn from the metrics stage's tables and,
# for sample runs and the posture, the raw frame logs: so they rebuild from the raw logs alone.
# One rule over a {figure} wildcard; FIGURES below is the table of figure -> what draws it.
# A figure is a target only when a stage of this workflow makes the metrics it draws.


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
    resources:
        **job_resources("plot_figure"),
    script:
        "../scripts/plot_figure.py"
