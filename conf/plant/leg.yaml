# The leg (shared/spec/plant.md). Geometry, tendon paths and the muscles' shape live in
# g2p/plant/leg.xml; the settings here and the variants below are edits applied to that one base
# model with mujoco.MjSpec.
timestep: 0.005        # s, one control sample per physics step
solver_tolerance: 1.0e-10
hinges:                # hip and knee alike
  damping: 1.0         # N m s/rad, viscous
  frictionloss: 3.0    # N m, dry friction
muscle_force: 6000.0   # N, each muscle's peak isometric force (MJCF muscle `force`)
# Link inertia: `published` = the inertials MuJoCo before 2.1.2 computed for the two links (its
# capsule inertia was approximate), which the paper's simulation used; `exact` = today's
# geometry-derived inertia. The default reproduces the system the paper simulated; experiment
# cyclical_exact_inertia runs the other (shared/spec/plant.md, "Link inertia").
link_inertia: published
published_inertia:     # body frame; iquat (w, x, y, z); inertia = principal moments (kg m^2)
  thigh: {mass: 3.7671402, ipos: [0.0, 0.0, -0.230091], iquat: [0.7071068, 0.0, 0.0, 0.7071068],
          inertia: [0.106331, 0.105831, 0.0045105]}
  shank: {mass: 3.6452025, ipos: [0.156009, 0.0, -0.156009], iquat: [0.2705981, 0.6532815, 0.6532815, 0.2705981],
          inertia: [0.0961855, 0.0956855, 0.004387]}
variants:
  in_air:              # babbling and every in-air task: chassis fixed to the world
    chassis_z: 0.10
    chassis_mass: 0.1
    slide_x: null
    slide_z: null
  gantry:              # locomotion with contact: lowered chassis on x and z slides
    chassis_z: -0.20
    chassis_mass: 0.1
    slide_x: {frictionloss: 10.0, damping: 0.0, springdamper: [0.0, 0.0]}
    slide_z: {frictionloss: 5.0, damping: 0.0, springdamper: [0.01, 10.0]}
  heavy:               # posture under a weight: heavy chassis on a free z slide
    chassis_z: 0.10
    chassis_mass: 10.0
    slide_x: null
    slide_z: {frictionloss: 3.0, damping: 0.0, springdamper: [0.0, 0.0]}
# Divergence is any of these MuJoCo warnings during a run, or a non-finite state.
divergence_warnings: [mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC]
# A run whose hip or knee angle leaves its joint range by more than this is invalid (rad). The
# limits are soft: bang-bang 0/1 activations push past them by up to 0.39 rad (gantry), 0.27
# (in_air), 0.26 (heavy), so only a state no activation can produce is flagged. Measured at the
# default hinges and muscle_force: re-measure it when overriding those (weaker damping or stronger
# muscles push further, and a normal run past the margin is counted diverged).
joint_range_margin: 0.5
