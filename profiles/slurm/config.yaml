__use_yte__: true  # YTE templating: the partition/account below come from the user's environment
__definitions__:
  - import os
# Run the pipeline on a SLURM cluster (pip install -e '.[cluster]'):
#   snakemake --workflow-profile profiles/slurm all
# Tested with Slurm 22.05 and snakemake-executor-plugin-slurm 2.8.0, with and without an
# accounting database (README, "On a cluster"). Nothing here is specific to one cluster.
executor: slurm
jobs: 200
# The most CPUs one submission asks for: a group job below (its short jobs run two at a time)
# or a rule whose threads follow workflow.cores. Raise it on clusters with bigger nodes.
cores: 2
latency-wait: 60
rerun-incomplete: true
retries: 1
# Job status: `squeue` works on clusters with and without accounting (slurmdbd); the plugin's
# default `sacct` hangs where accounting is disabled and misses `scancel`led jobs where it is not.
# Finished jobs must stay in `squeue` for the cluster's MinJobAge (default 300 s), longer than the
# plugin's longest wait between checks (180 s, reached only while no job finishes); the plugin
# switches to `sacct` by itself where MinJobAge is under 3 x the initial wait below.
slurm-status-command: squeue
# First check 5 s after a submission and again 5 s after any job finished (the wait grows by
# 10 s per check while none finishes): the study's jobs are many and short.
seconds-between-status-checks: 5
slurm-init-seconds-before-status-checks: 5
# Partition and account: the cluster's defaults, unless the user's sbatch environment
# (SBATCH_PARTITION, SBATCH_ACCOUNT) names them; the plugin would otherwise pass the default
# partition explicitly and guess an account from past jobs.
default-resources:
  mem_mb: 2000
  runtime: 30
  ?if os.environ.get("SBATCH_PARTITION"):
    slurm_partition: ?os.environ["SBATCH_PARTITION"]
  ?if os.environ.get("SBATCH_ACCOUNT"):
    slurm_account: ?os.environ["SBATCH_ACCOUNT"]
set-resources:
  refine:
    mem_mb: 8000
    runtime: 180
  plot_figure:
    runtime: 5
# Short jobs share a submission instead of each waiting a scheduler cycle: a learner's babbling
# and map training run as one job; metrics, statistics, tables, figures, recordings and the
# report of the whole study run as few jobs (up to `group-components` independent parts each).
groups:
  babble: learn
  train_map: learn
  compute_metrics: post
  statistics: post
  summary_table: post
  plot_figure: post
  record_run: post
  record_summary: post
  record_babbling: post
  record_training: post
  write_report: post
  report_front_page: post
group-components:
  post: 1000
