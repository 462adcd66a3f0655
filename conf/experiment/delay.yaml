number: 8
title: Feedback delay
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
# One closed-loop run per value; the open loop runs once per task as the reference.
closed_sweep: {param: delay, values: [0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]}
sample_trial: 0
