from g2p.pipeline import job
from g2p.record import record_run

with job(snakemake) as cfg:  # noqa: F821
    smk = snakemake  # noqa: F821
    out = record_run(cfg, [smk.input.runs], cfg["experiment_name"], int(smk.wildcards.trial), smk.output[0],
                     cfg["refinements"], cfg["diverged"], learner=cfg["learner"],
                     loss_paths=[smk.input.loss] if "loss" in smk.input.keys() else [])
    print(f"{out}: {out.stat().st_size} bytes")
