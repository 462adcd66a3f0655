# The physics floor of a run (reports/report.md, provenance): a short mujoco.rollout of the
# in-air model inside the same `snakemake` run gives the us per physics step this machine
# needs; the floor is (total physics steps x us per step) / cores.
plant: in_air
trials: 8                  # rollouts of one calibration (one MjData each, one thread)
seconds: 5.0               # simulated seconds per rollout
repeats: 3                 # the best of these many timings is kept
