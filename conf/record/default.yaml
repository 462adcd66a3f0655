# Rerun recordings rebuilt from the Parquet raw logs (g2p.record): which runs the pipeline
# records by default, how densely they are drawn, and how they look. Colours come from the one
# palette (conf/palette/paper.yaml, g2p.palette); the numbers here only derive shades from it.
sample:                     # the default set, written under reports/recordings/
  evaluation: all           # evaluation experiments with a sample-run recording: all, or a list of names
  refinement: [switched_maps]  # refinement experiments recorded across their refinements
  trial: sample_trial       # the trial recorded: each experiment's sample_trial, or an integer
  learner: 0                # evaluation experiments: whose main map's runs (0..main_map.learners-1);
                            # a refinement study's learner is its trial. Also the learner whose
                            # babbling is recorded (the map-training recording shows every learner)
  refinement_every: 1       # those play refinements 1, 1+n, 1+2n, ... and always the last
  summaries: all            # experiments with a summary recording: all, or a list of names
  diverged: skip            # a diverged run in the default set: skip (leave its leg out, named in the
                            # recording's note) or fail; `g2p record` always fails on one
max_conditions: 3           # sweeps (delay, gains, babbling): draw at most this many conditions, spread
                            # evenly from the first to the last; null draws every one
decimate:                   # a recording keeps every n-th logged frame (frame 0 always)
  pose_every: 8             # 3-D poses: 8 x 5 ms = 25 Hz, smooth enough to watch a 0.5 s cycle
  signal_every: 4           # plotted signals: 50 Hz, 25 samples in the shortest (0.5 s) cycle
  across_refinements: 2     # a recording of several refinements (R runs per leg in one file) keeps
                            # every 2nd of those: 12.5 Hz poses, 25 Hz signals (the default set <= 100 MB)
layout:
  run_spacing: 1.6          # m between the legs drawn side by side (along y, the hinge axis)
  floor_margin: 1.0         # m of floor drawn beyond where the legs reach
  floor_thickness: 0.02     # m
  label_lift: 0.15          # m above a leg's chassis box, where its name is drawn
  label_stagger: 0.5        # m higher for each further leg: the camera looks along the row of legs,
                            # and names at one height would overlap
pose_tolerance: 1.0e-6      # m; a logged chassis position the plant cannot reach this closely is an error
style:
  tendon_radius: 0.012      # m
  tendon_idle: [90, 90, 90] # a tendon at zero activation; at full activation it has its muscle's colour
  foot_radius: 0.025        # m
  label_dot_radius: 0.03    # m, the dot in the leg's colour under its name
  # The viewer follows the system's light or dark theme: the palette's desired colour (black, for
  # the figures' white paper) is mixed this far toward white, a mid grey that reads on both.
  desired_lift: 0.5
  desired_alpha: 150        # 0..255: the desired line is drawn thick and translucent, over the runs
  desired_width: 5.0        # px
  ghost_alpha: 160          # the desired pose's wireframe
  run_width: 1.5            # px, a run's angle and error lines
  # Several sweep conditions of one loop: its colour mixed toward white, from 0 (first condition)
  # to this (last), so they read as shades of the loop colour.
  condition_tint: 0.6
  activation:               # activation lines take their muscle's (tendon's) colour, per loop:
    shade: {open: 0.6, closed: 1.0}   # brightness (colour scaled by this)
    width: {open: 1.0, closed: 2.5}   # px
  joint_path_radius: 0.004  # rad, hip-knee paths in the 2-D joint-space views (desired: twice)
  coverage_radius: 0.008    # rad, the babbling's visited hip-knee angles
  second_series_shade: 0.6  # the knee's correction (and chassis z) in its run's colour scaled by this
summary:                    # summary recordings: mean ± sd over members (learners or trials), every member
  mean_width: 3.0           # px
  sd_tint: 0.45             # the mean ± sd lines: the row's colour mixed this far toward white
  member_tint: 0.3          # every member's own thin line
camera:                     # the eye looks at the middle of the legs from this direction
  direction: [0.42, -0.9, 0.18]
  distance: 4.4             # m, for one leg
  distance_per_leg: 1.0     # m more for each further leg side by side
  view_per_leg_on_slide: true  # on a forward slide (gantry) each leg gets its own 3-D view following its chassis
babbling:                   # the babbling recording (the sample learner's main-map babbling)
  window: 60.0              # s of babbling drawn in 3-D and plotted; the coverage uses every sample
  region_task: point_to_point  # the task whose hip_range x knee_range is outlined on the coverage
  coverage_every: 5         # every n-th sample plotted on the coverage view
training:                   # the map-training recording (every main-map learner)
  window: 10.0              # s of held-out babbling (the next learner's) for predicted vs applied
view:                       # `g2p view` on a machine without a display serves the web viewer
  bind: 127.0.0.1
  web_viewer_port: 9090
  grpc_port: 9876
  screenshot:               # python -m g2p.record.screenshot (headless Chromium on the web viewer)
    browser: chromium
    window: [1600, 1000]    # px
    wait: 40                # s of real time for the viewer to compile and load the recording
    server_timeout: 30      # s for the viewer's web server to come up
