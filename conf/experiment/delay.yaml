number: 8
title: Feedback delay
kind: evaluation
plant: in_air
trials: 50
task: cyclical
task_params: {}
trial_sweep: null
# One closed-loop run per value; the open loop runs once per task as the reference.
closed_sweep: {param: delay, values: [0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]}
sample_trial: 0
