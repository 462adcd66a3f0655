# Ramp-free steps between random postures (shared/spec/experiments.md, "Point-to-point").
n_targets: 10
hold: 2.5                # s per target (500 samples)
hip_range: [-1.0471975511965976, 1.0471975511965976]   # U(-pi/3, pi/3)
knee_range: [-1.5707963267948966, 0.0]                 # U(-pi/2, 0)
