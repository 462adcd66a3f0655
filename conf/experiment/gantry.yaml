number: 5
title: Locomotion on the gantry
kind: evaluation
plant: gantry
trials: 50
task: cyclical
# Experiments 2, 5, 8, 11 and 12 (cyclical_exact_inertia) draw the same tasks (the published study
# reset its generator to one seed before each), so they are paired with each other as well as
# across learners.
task_stream: cyclical_50
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
