# `g2p demo`: babble, train one map, run random cyclical tasks open- and closed-loop.
babbling_duration: 300.0   # s (5 minutes)
tasks: 5
task: cyclical
plant: in_air
seed_key: 0                # which babbling/map seed under the root seed
