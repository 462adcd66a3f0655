number: 6
title: Refinement on the same task
kind: refinement
plant: in_air
trials: 5                # independent learners (own babbling seed) on the same task; the paper shows one
task: cyclical
task_params: {features: ones}
trial_sweep: null
closed_sweep: null
sample_trial: 0
babbling_durations: [60.0]   # s; one learner line per duration
refinements: 50
new_task_each_refinement: false
# (controller, map) rows run at every refinement; a map is refit only on its own loop's run.
rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]
