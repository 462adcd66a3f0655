from g2p.experiments.calibrate import write_calibration
from g2p.pipeline import job

with job(snakemake) as cfg:  # noqa: F821
    write_calibration(cfg, snakemake.output[0])  # noqa: F821
