# Rerun recordings rebuilt from the Parquet raw logs (g2p.record): which runs the pipeline
# records by default, how densely they are drawn, and how they look. Colours are RGB(A) 0..255.
sample:                     # the default set, written under reports/recordings/
  evaluation: all           # evaluation experiments with a sample-run recording: all, or a list of names
  refinement: [switched_maps]  # refinement experiments recorded across their refinements
  trial: sample_trial       # the trial recorded: each experiment's sample_trial, or an integer
  refinement_every: 6       # those play refinements 1, 1+n, 1+2n, ... and always the last
  summaries: all            # experiments with a summary recording: all, or a list of names
  diverged: skip            # a diverged run in the default set: skip (leave its leg out, named in the
                            # recording's note) or fail; `g2p record` always fails on one
max_conditions: 3           # sweeps (delay, gains, babbling): draw at most this many conditions, spread
                            # evenly from the first to the last; null draws every one
decimate:                   # a recording keeps every n-th logged frame (frame 0 always)
  pose_every: 8             # 3-D poses: 8 x 5 ms = 25 Hz, smooth enough to watch a 0.5 s cycle
  signal_every: 4           # plotted signals: 50 Hz, 25 samples in the shortest (0.5 s) cycle
layout:
  run_spacing: 1.6          # m between the legs drawn side by side (along y, the hinge axis)
  floor_margin: 1.0         # m of floor drawn beyond where the legs reach
  floor_thickness: 0.02     # m
pose_tolerance: 1.0e-6      # m; a logged chassis position the plant cannot reach this closely is an error
style:
  tendon_radius: 0.012      # m
  tendon_idle: [90, 90, 90] # a tendon at zero activation; at full activation it has its MJCF colour
  foot_radius: 0.025        # m
  ghost: [235, 235, 235, 160]   # the desired pose, drawn as a wireframe
  desired: [140, 140, 140]  # desired angles in the plots
  # Runs of one controller take these colours in turn (several maps or sweep conditions).
  palette:
    open: [[230, 120, 30], [200, 60, 60], [240, 190, 40], [170, 90, 40]]
    closed: [[40, 120, 220], [40, 170, 130], [120, 80, 200], [30, 190, 220], [90, 130, 60], [60, 60, 160]]
  muscle_shade: [1.0, 0.75, 0.5]  # activation series of one run: its colour scaled per muscle
camera:                     # the eye looks at the middle of the legs from this direction
  direction: [0.42, -0.9, 0.18]
  distance: 4.4             # m, for one leg
  distance_per_leg: 1.0     # m more for each further leg side by side
  track_moving_chassis: true  # on a forward slide (gantry) the eye follows the leg that travels farthest
view:                       # `g2p view` on a machine without a display serves the web viewer
  bind: 127.0.0.1
  web_viewer_port: 9090
  grpc_port: 9876
  screenshot:               # python -m g2p.record.screenshot (headless Chromium on the web viewer)
    browser: chromium
    window: [1600, 1000]    # px
    wait: 40                # s of real time for the viewer to compile and load the recording
    server_timeout: 30      # s for the viewer's web server to come up
