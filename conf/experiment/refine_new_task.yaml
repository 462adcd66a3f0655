number: 7
title: Refinement with a new task each time
kind: refinement
plant: in_air
trials: 5                # independent learners, each meeting a new task per refinement; the paper shows one
task: cyclical
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
babbling_durations: [60.0]
refinements: 50
new_task_each_refinement: true
rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]
