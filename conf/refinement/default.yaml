# Learning from each experience (shared/spec/experiments.md, "Refinement").
drop_fraction: 0.2       # first share of each run's samples dropped before appending
warm_start: true
