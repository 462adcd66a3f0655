number: 1
title: Cycle period
kind: evaluation
plant: in_air
trials: 50
task: cyclical
task_params: {features: ones}
# Trial i runs with period linspace(start, stop, trials)[i].
trial_sweep: {param: period, start: 0.5, stop: 10.0}
closed_sweep: null
sample_trial: 10         # the sample run (T = 2.44 s, the period nearest 2.5 s at 50 trials)
