# What each job asks its executor for: Snakemake's `mem_mb` (MB: a SLURM job's --mem, the local
# scheduler's --resources mem_mb) and `runtime` (minutes: a SLURM job's --time). Requests, not
# parameters of the study: changing one reruns no job. Snakemake's --set-resources RULE:mem_mb=N
# still overrides any of them for one invocation. Keys are the rules (babble_<g> and train_map_<g>,
# one rule per group of learners, share `babble` and `train_map`).
calibrate: {mem_mb: 500, runtime: 5}
babble:                      # a group of pipeline.maps_per_job learners (5: 1000 MB, 10 min; measured 0.23 GB, 5 s)
  mem_mb: 500
  runtime: 5
  mem_mb_per_learner: 100
  runtime_per_learner: 1
train_map:                   # likewise (5 learners: 2000 MB, 30 min; measured 0.42 GB, 8 s)
  mem_mb: 1000
  runtime: 10
  mem_mb_per_learner: 200
  runtime_per_learner: 4
evaluate:                    # mem_mb + mem_mb_per_million_steps x the job's physics steps / 1e6, at least twice
  mem_mb: 500                # the peaks measured on 5513227 (max RSS: posture, 28 k steps, 157 MB; delay,
  mem_mb_per_million_steps: 300  # 6.0 M, 738-759 MB; cycle_period shard 0, 5.9 M, 1046 MB, which asks 2271 MB)
  runtime: 60
refine: {mem_mb: 2000, runtime: 120}   # at least twice the peaks measured (max RSS 442-793 MB, default study, 25 learners a job)
compute_metrics: {mem_mb: 4000, runtime: 10}
summary_table: {mem_mb: 1000, runtime: 10}
statistics: {mem_mb: 1000, runtime: 10}
plot_figure: {mem_mb: 2000, runtime: 10}
record_run: {mem_mb: 2000, runtime: 10}
record_summary: {mem_mb: 1000, runtime: 5}
record_babbling: {mem_mb: 1000, runtime: 5}
record_training: {mem_mb: 1000, runtime: 5}
write_report: {mem_mb: 2000, runtime: 10}
seed_claims: {mem_mb: 2000, runtime: 10}
summarize_robustness: {mem_mb: 1000, runtime: 10}
report_front_page: {mem_mb: 500, runtime: 10}
