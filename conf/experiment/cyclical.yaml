number: 2
title: Cyclical movements in-air
kind: evaluation
plant: in_air
trials: 50
task: cyclical
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
