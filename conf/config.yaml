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
  - calibration: default
  - resources: default   # what each job asks its executor for (memory, time)
  - _self_

# Modules imported before validation; tasks they register with @g2p.tasks.register are usable
# by experiments (a new task = a registered function + conf/experiment/<name>.yaml).
task_modules: []
seed: 2019               # root of every generator: tasks, babbling, map init and shuffling
pipeline:
  shard_size: 50         # trials per evaluate job; each job runs its trials in lockstep
  shard_learners: 10     # learners per evaluate job (a job runs its learners x trials in lockstep)
  max_shard_steps: 6000000  # physics steps per evaluate job at most (memory ~ 100-180 bytes per step: the default study's
                         # largest, cycle_period shard 0, 5.9 M steps, peaks at 1.05 GB); also the longest run.
                         # Fewer, bigger jobs pay fewer start-ups
  max_jobs: 20000        # jobs the study may make at most (a bigger study: raise it, e.g. on a cluster); changing it reruns no study job
  refine_shard_size: 25  # learners' trials per refine job (all refit as one batched computation)
  maps_per_job: 5        # learners whose main maps one train_map job fits together (one batched training); no number depends on it
  torch_threads: 1       # intra-op threads per job (Snakemake runs jobs side by side)
  malloc_mmap_threshold: 1048576  # bytes: every job's allocations at least this big are mapped and handed back
                         # when freed (glibc's MALLOC_MMAP_THRESHOLD_, which other C libraries ignore; 0 = the C
                         # library's default, at most 33554432). Without it a refine job's growing pools fragment
                         # the heap (switched_maps shard 0: peak 1519 MB, with it 873 MB). Changing it reruns no job
  check_every: 200       # steps between divergence checks in the simulator
  lockstep_group: 256    # closed-loop trials stepped in lockstep at most (a group runs its whole run, then the next)
# The vector kernels every job computes with. x86-64-v3: torch's, MKL's and numpy's AVX2 kernels on
# any x86-64 CPU (an AVX-512 CPU rounds differently, so without this the same config gives other
# maps and numbers there); native: each machine its fastest (results then depend on the CPU).
numerics:
  isa: x86-64-v3
# The population of learners the evaluation experiments run: learner m babbles with seed key
# seed_key + m (its own babbling, map initialisation and shuffling streams) and trains its own
# map; every learner runs the same tasks, so results speak about the learner, not one draw.
main_map:
  babbling_duration: ${babbling.duration}
  learners: 10
  seed_key: 0
