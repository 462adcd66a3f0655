number: 9
title: Babbling duration
kind: refinement
plant: in_air
trials: 5                # learners per babbling duration; the paper shows one
task: cyclical
task_params: {features: ones}
trial_sweep: null
closed_sweep: null
sample_trial: 0
babbling_durations: [60.0, 150.0, 300.0]
refinements: 25
new_task_each_refinement: false
rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]
