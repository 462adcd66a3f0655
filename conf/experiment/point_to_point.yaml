number: 3
title: Point-to-point movements in-air
kind: evaluation
plant: in_air
trials: 50
task: point_to_point
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
