from g2p.pipeline import job
from g2p.report.robustness import run_seed

with job(snakemake) as cfg:  # noqa: F821
    run_seed(cfg["robustness_seed"], snakefile=snakemake.params.snakefile, overrides=cfg["overrides"],  # noqa: F821
             conf_dir=cfg["conf_dir"], cores=snakemake.threads, targets=cfg["targets"],  # noqa: F821
             out=snakemake.output[0])  # noqa: F821
