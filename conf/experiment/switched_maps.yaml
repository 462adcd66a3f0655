number: 10
title: Switched inverse maps
kind: refinement
plant: in_air
trials: 50               # tasks, each with its own 1-min babbling and maps
task: cyclical
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
babbling_durations: [60.0]
refinements: 25
new_task_each_refinement: false
rows: [[open, ol_map], [closed, cl_map], [open, cl_map], [closed, ol_map]]
