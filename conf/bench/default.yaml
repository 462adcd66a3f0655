# `g2p bench` / `python -m g2p.bench`: physics and training throughput.
trials: 50                 # closed-loop trials in lockstep
task: cyclical             # 25 s cyclical runs (10 cycles of 2.5 s)
babbling_duration: 60.0    # s, for the map the closed loop uses
rollout_threads: 1         # mujoco.rollout threads for the baseline (the lockstep loop uses one)
train_samples: 60000
train_maps: [1, 10, 100]
train_epochs: 3            # epochs timed per training benchmark
repeats: 3                 # best-of repeats for the physics timings
