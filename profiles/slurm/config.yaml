__use_yte__: true  # YTE templating: the partition/account below come from the user's environment
__definitions__:
  - import os
# Run the pipeline on a SLURM cluster (pip install -e '.[cluster]'):
#   snakemake --workflow-profile profiles/slurm all
# Tested with Slurm 22.05 and snakemake-executor-plugin-slurm 2.8.0 on the one-node test cluster
# (.ci/slurm/up.sh), without and with an accounting database (G2P_SLURM_ACCOUNTING=1: slurmdbd,
# MariaDB); README, "On a cluster". Nothing here is specific to one cluster.
executor: slurm
jobs: 200
# The most CPUs one submission asks for: a group job below (its short jobs run two at a time)
# or a rule whose threads follow workflow.cores. Raise it on clusters with bigger nodes.
cores: 2
latency-wait: 60
rerun-incomplete: true
retries: 1
# Job status: `squeue` works on clusters with and without accounting (slurmdbd); the plugin's
# default `sacct` hangs where accounting is disabled, and where it is not it reports a `scancel`led
# job as `CANCELLED by <uid>`, which the plugin does not take for a failure: the workflow waits.
# Finished jobs must stay in `squeue` for the cluster's MinJobAge (default 300 s), longer than the
# plugin's longest wait between checks (180 s, reached only while no job finishes); the plugin
# switches to `sacct` by itself where MinJobAge is under 3 x the initial wait below.
slurm-status-command: squeue
# First check 5 s after a submission and again 5 s after any job finished (the wait grows by
# 10 s per check while none finishes): the study's jobs are many and short.
seconds-between-status-checks: 5
slurm-init-seconds-before-status-checks: 5
# Partition and account: the cluster's defaults (with accounting, the user's default account),
# unless the user's sbatch environment (SBATCH_PARTITION, SBATCH_ACCOUNT) names them; the plugin
# would otherwise pass the default partition explicitly. Its guess of an account from past jobs
# fails on every cluster in 2.8.0 (`sacct: invalid option -- '1'`; harmless). An account given
# is checked with `sacctmgr`: the run stops unless it is one of the user's accounts.
default-resources:
  mem_mb: 2000
  runtime: 30
  ?if os.environ.get("SBATCH_PARTITION"):
    slurm_partition: ?os.environ["SBATCH_PARTITION"]
  ?if os.environ.get("SBATCH_ACCOUNT"):
    slurm_account: ?os.environ["SBATCH_ACCOUNT"]
# Every rule's mem_mb and runtime come from conf/resources (the one place; --set-resources still
# overrides one invocation's); default-resources above serve only a rule that declares none.
# Short jobs share a submission instead of each waiting a scheduler cycle: a group of learners'
# babbling and map training run as one job (group `learn`, set by those rules themselves: a rule
# per group of learners, workflow/rules/maps.smk); metrics, statistics, tables, figures,
# recordings and the report of the whole study run as few jobs (up to `group-components`
# independent parts each).
groups:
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
