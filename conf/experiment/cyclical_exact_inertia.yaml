number: 12
title: Cyclical movements in-air, exact link inertia
# Experiment 2's tasks on the in-air plant with MuJoCo's exact (geometry-derived) link inertia
# instead of the published simulation's, with its own learners babbled on that plant (same
# seed keys): the effect of the physics choice, side by side with experiment 2.
kind: evaluation
plant: in_air
link_inertia: exact
trials: 50
task: cyclical
task_stream: cyclical_50
task_params: {}
trial_sweep: null
closed_sweep: null
sample_trial: 0
