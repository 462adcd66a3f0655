# The leg (shared/spec/plant.md). Geometry and muscles live in g2p/plant/leg.xml; the
# variants below are edits applied to that one base model with mujoco.MjSpec.
timestep: 0.005        # s, one control sample per physics step
solver_tolerance: 1.0e-10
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
