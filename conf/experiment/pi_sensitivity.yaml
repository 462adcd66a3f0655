number: 11
title: PI gain sensitivity
kind: evaluation
plant: in_air
trials: 50
task: cyclical
# Experiments 2, 5, 8, 11 and 12 (cyclical_exact_inertia) draw the same tasks (the published study
# reset its generator to one seed before each), so they are paired with each other as well as
# across learners.
task_stream: cyclical_50
task_params: {}
trial_sweep: null
# Gains (P, I) * 2**k for each k.
closed_sweep: {param: gain_exponent, values: [-6, -5, -4, -3, -2, -1, 0, 1, 2, 3, 4, 5, 6]}
sample_trial: 0
