number: 7
title: Refinement with a new task each time
kind: refinement
plant: in_air
trials: 50
task: cyclical
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
babbling_durations: [60.0]
refinements: 50
new_task_each_refinement: true
rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]
