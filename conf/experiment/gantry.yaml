number: 5
title: Locomotion on the gantry
kind: evaluation
plant: gantry
trials: 50
task: cyclical
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
