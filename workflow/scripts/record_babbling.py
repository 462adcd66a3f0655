from g2p.pipeline import job
from g2p.record.stages import record_babbling

with job(snakemake) as cfg:  # noqa: F821
    smk = snakemake  # noqa: F821
    out = record_babbling(cfg, smk.input[0], smk.output[0], inertia=smk.wildcards.inertia)
    print(f"{out}: {out.stat().st_size} bytes")
