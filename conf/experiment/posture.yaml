number: 4
title: Holding a posture under a weight
kind: evaluation
plant: heavy
trials: 1
task: posture
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
# The leg counts as collapsed if the chassis ends this far below its height with the
# leg standing straight on the floor (m).
collapse_drop: 0.15
# The hold-phase error is the tracking error over the run's last hold_window s (metric hold_error).
hold_window: 1.0
