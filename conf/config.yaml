# Root config. Experiments (conf/experiment/*.yaml) and tasks (conf/task/*.yaml) are
# discovered by g2p.config and mounted at experiment.<file name> and task.<file name>;
# a preset (conf/preset/*.yaml, e.g. preset=quick) is applied after them.
defaults:
  - plant: leg
  - babbling: default
  - map: mlp
  - controller: pi
  - refinement: default
  - stats: default
  - figures: default
  - reference: published
  - record: default
  - demo: default
  - bench: default
  - report: claims
  - palette: paper
  - _self_

# Modules imported before validation; tasks they register with @g2p.tasks.register are usable
# by experiments (a new task = a registered function + conf/experiment/<name>.yaml).
task_modules: []
seed: 2019               # root of every generator: tasks, babbling, map init and shuffling
pipeline:
  shard_size: 25         # trials per evaluate job; each job runs its trials in lockstep
  refine_shard_size: 25  # learners' trials per refine job (all refit as one batched computation)
  torch_threads: 1       # intra-op threads per job (Snakemake runs jobs side by side)
  check_every: 200       # steps between divergence checks in the simulator
  progress_every: 1000   # steps between progress lines in the logs
# Which (babbling duration, seed) produce the map the evaluation experiments use.
main_map:
  babbling_duration: ${babbling.duration}
