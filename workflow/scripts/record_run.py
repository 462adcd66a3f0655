from g2p.pipeline import job
from g2p.record import record_run

with job(snakemake) as cfg:  # noqa: F821
    out = record_run(cfg, list(snakemake.input), cfg["experiment_name"], int(snakemake.wildcards.trial),  # noqa: F821
                     snakemake.output[0], cfg["refinements"], cfg["diverged"])  # noqa: F821
    print(f"{out}: {out.stat().st_size} bytes")
