# @package _global_
# A first look and CI: every stage on a few trials, short babbling.
babbling:
  duration: 60.0
map:
  max_epochs: 30
main_map:
  learners: 2
pipeline:
  shard_size: 2
  shard_learners: 1
experiment:
  cycle_period: {trials: 4, sample_trial: 1}
  cyclical: {trials: 3}
  cyclical_exact_inertia: {trials: 3}
  point_to_point: {trials: 2}
  gantry: {trials: 2}
  delay: {trials: 2, closed_sweep: {param: delay, values: [0, 10, 20]}}
  pi_sensitivity: {trials: 2, closed_sweep: {param: gain_exponent, values: [-6, 0, 6]}}
  refine_same_task: {trials: 2, refinements: 3}
  refine_new_task: {trials: 2, refinements: 3}
  babbling_duration: {trials: 2, refinements: 3, babbling_durations: [30.0, 60.0]}
  switched_maps: {trials: 3, refinements: 3}
