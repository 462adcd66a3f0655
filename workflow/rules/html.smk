# The HTML report's front page (`snakemake --report`): reports/report.md rendered to an HTML
# fragment that workflow/report/workflow.rst includes, so the verdicts are read in the browser.


rule report_front_page:
    input:
        g2p_paths.REPORT_MD,
    output:
        report(g2p_html.FRONT_PAGE, caption="../report/front_page.rst", category="Report"),
    log:
        "logs/report_front_page/front_page.log",
    params:
        palette=CFG["palette"],
    threads: 1
    resources:
        **job_resources("report_front_page"),
    run:
        g2p_html.write_front_page(input[0], output[0], params.palette)
