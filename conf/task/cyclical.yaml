# Cyclical task from spoke features (shared/spec/experiments.md, "Cyclical").
period: 2.5              # s, cycle period T
cycles: 10
n_features: 10
features: random         # random: U(0, 1) per trial; ones: all ones; or a list of 10 values
hip_amplitude: 1.0471975511965976    # pi/3 rad
knee_amplitude: 1.5707963267948966   # pi/2 rad
