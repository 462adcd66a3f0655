# Motor babbling (shared/spec/experiments.md, "Motor babbling").
duration: 300.0        # s (5 minutes); the learning-from-experience studies use 60 s
switch_probability: 0.005   # per 5 ms step, per muscle
initial_level: 0.0
drop_samples: 1000     # first samples dropped (5 s)
plant: in_air
