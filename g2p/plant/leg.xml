<!-- The tendon-driven leg: two hinges (hip, knee) driven by three Hill-type muscles.
     Numbers from shared/spec/plant.md. This is the base model; the in-air, gantry and heavy
     variants are derived from it in g2p/plant/model.py with mujoco.MjSpec, which also sets the
     timestep, solver tolerance, hinge damping and friction and muscle force from conf/plant
     (the values written here are the same, so the file also loads on its own). -->
<mujoco model="g2p_leg">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.005" solver="Newton" tolerance="1e-10"/>

  <default>
    <default class="leg_hinge">
      <joint type="hinge" axis="0 1 0" limited="true" damping="1" frictionloss="3"/>
    </default>
    <default class="wrap">
      <geom type="cylinder" size="0.1" mass="0.3" rgba="0.55 0.55 0.6 1"/>
    </default>
    <default class="link">
      <geom type="capsule" size="0.045" rgba="0.85 0.65 0.45 1"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0 -3 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.5" size="5 5 0.1" rgba="0.3 0.35 0.3 1"/>
    <body name="chassis" pos="0 0 0.10">
      <geom name="chassis_box" type="box" pos="0 0 1.7" size="0.50 0.30 0.25" mass="0.1" rgba="0.4 0.45 0.6 1"/>
      <site name="M0" pos="0.40 0 1.8" size="0.02"/>
      <site name="M2" pos="0.40 0 1.5" size="0.02"/>
      <site name="M1" pos="-0.40 0 1.5" size="0.02"/>
      <body name="thigh" pos="0 0 0.5">
        <joint name="hip" class="leg_hinge" range="-60 60"/>
        <geom name="hip_cylinder" class="wrap" fromto="0 -0.05 0 0 0.05 0"/>
        <geom name="thigh_link" class="link" fromto="0 0 0 0 0 -0.50"/>
        <site name="hip_side_back" pos="-0.15 0 0" size="0.01"/>
        <site name="hip_side_front" pos="0.15 0 0" size="0.01"/>
        <site name="thigh_via_front_upper" pos="0.05 0 -0.1" size="0.01"/>
        <site name="thigh_via_back_upper" pos="-0.05 0 -0.1" size="0.01"/>
        <site name="thigh_via_back_lower" pos="-0.1 0 -0.25" size="0.01"/>
        <site name="thigh_via_mid_lower" pos="0 0 -0.25" size="0.01"/>
        <site name="thigh_via_front_lower" pos="0.1 0 -0.25" size="0.01"/>
        <body name="shank" pos="0 0 -0.5">
          <joint name="knee" class="leg_hinge" range="-90 0" ref="-45"/>
          <geom name="knee_cylinder" class="wrap" fromto="0 -0.05 0 0 0.05 0"/>
          <geom name="shank_link" class="link" fromto="0 0 0 0.34 0 -0.34"/>
          <site name="knee_side_back" pos="-0.15 0 0" size="0.01"/>
          <site name="knee_side_front" pos="0.15 0 0" size="0.01"/>
          <site name="shank_via_back" pos="-0.05 0 -0.1" size="0.01"/>
          <site name="shank_via_front" pos="0.05 0 -0.1" size="0.01"/>
          <site name="foot" pos="0.34 0 -0.34" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="T0" width="0.01" rgba="0.8 0.2 0.2 1">
      <site site="M0"/>
      <geom geom="hip_cylinder" sidesite="hip_side_back"/>
      <site site="thigh_via_mid_lower"/>
      <geom geom="knee_cylinder" sidesite="knee_side_front"/>
      <site site="shank_via_front"/>
    </spatial>
    <spatial name="T1" width="0.01" rgba="0.2 0.6 0.2 1">
      <site site="M1"/>
      <geom geom="hip_cylinder" sidesite="hip_side_front"/>
      <site site="thigh_via_front_upper"/>
    </spatial>
    <spatial name="T2" width="0.01" rgba="0.2 0.3 0.8 1">
      <site site="M2"/>
      <geom geom="hip_cylinder" sidesite="hip_side_back"/>
      <site site="thigh_via_back_lower"/>
      <geom geom="knee_cylinder" sidesite="knee_side_back"/>
      <site site="shank_via_back"/>
    </spatial>
  </tendon>

  <actuator>
    <muscle name="A0" tendon="T0" ctrlrange="0 1" force="6000"/>
    <muscle name="A1" tendon="T1" ctrlrange="0 1" force="6000"/>
    <muscle name="A2" tendon="T2" ctrlrange="0 1" force="6000"/>
  </actuator>
</mujoco>
