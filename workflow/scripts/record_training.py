from g2p.pipeline import job
from g2p.record.stages import record_training

with job(snakemake) as cfg:  # noqa: F821
    smk = snakemake  # noqa: F821
    out = record_training(cfg, list(smk.input.maps), list(smk.input.babbling), smk.output[0])
    print(f"{out}: {out.stat().st_size} bytes")
