# Run the pipeline on a SLURM cluster (pip install -e '.[cluster]'):
#   snakemake --workflow-profile profiles/slurm all
# Each rule declares threads, mem_mb and runtime (minutes); evaluate and refine jobs are
# shards of trials, so more trials mean more jobs, not longer ones.
executor: slurm
jobs: 200
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  slurm_partition: "compute"   # set to your cluster's partition
  slurm_account: ""            # set to your account if your cluster requires one
  mem_mb: 2000
  runtime: 30
set-resources:
  refine:
    mem_mb: 8000
    runtime: 180
