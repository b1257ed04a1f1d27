<mujoco model="friwalk">
  <!-- A four-wheel rollator guided only by brakes on its two rear wheels (viscous dampers here;
       a friction brake is the wheel joints' frictionloss, set at run time).
       Chassis frame: origin at the rear-axle mid-point at axle height, x forward, y left, z up.
       Every physical choice is explained in README.md. -->
  <compiler angle="radian" autolimits="true"/>

  <option integrator="implicitfast" cone="elliptic" impratio="10" timestep="0.002"/>

  <default>
    <default class="friwalk">
      <default class="collision">
        <geom group="3" condim="3" friction="1" solref="0.005 1"/>
        <!-- Rear wheels: hinge damping = rolling resistance b_w. The collision sphere gives one
             contact under the hub; a cylinder's two rim contacts lock its yaw (README).
             solreffriction/solimpfriction: the friction brake (dof_frictionloss, set at run
             time; zero here) as hard as MuJoCo allows: time constant 2 h, impedance 0.9999. -->
        <default class="wheel">
          <joint axis="0 1 0" damping="0.1" solreffriction="0.004 1"
            solimpfriction="0.9999 0.99999 0.001 0.5 2"/>
          <geom type="sphere" size="0.1"/>
        </default>
        <default class="caster_wheel">
          <joint axis="0 1 0"/>
          <geom type="sphere" size="0.075" mass="0.12"/>
        </default>
      </default>
      <default class="caster">
        <joint axis="0 0 1" damping="0.002"/>
      </default>
      <default class="brake">
        <damper kv="0.1" ctrlrange="0 1"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.35 0.35 0.4 1"/>
        <default class="frame">
          <geom type="capsule" size="0.012" rgba="0.55 0.6 0.7 1"/>
        </default>
        <default class="tyre">
          <geom type="cylinder" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.1" childclass="friwalk">
      <freejoint name="root"/>
      <site name="axle_mid" size="0.01" rgba="1 0 0 1"/>
      <site name="imu" pos="0.12 0 0.09" size="0.01" rgba="0 1 0 1"/>
      <site name="handle_left" pos="-0.1 0.25 0.78" size="0.01" rgba="0 0 1 1"/>
      <site name="handle_right" pos="-0.1 -0.25 0.78" size="0.01" rgba="0 0 1 1"/>
      <!-- Frame tubes and payload: non-colliding geoms that carry the chassis mass. -->
      <geom name="rear_post_left" class="frame" fromto="0 0.21 0 -0.06 0.21 0.78" mass="0.7"/>
      <geom name="rear_post_right" class="frame" fromto="0 -0.21 0 -0.06 -0.21 0.78" mass="0.7"/>
      <geom name="grip_left" class="frame" fromto="-0.03 0.25 0.78 -0.17 0.25 0.78" size="0.016"
        mass="0.15" rgba="0.1 0.1 0.1 1"/>
      <geom name="grip_right" class="frame" fromto="-0.03 -0.25 0.78 -0.17 -0.25 0.78" size="0.016"
        mass="0.15" rgba="0.1 0.1 0.1 1"/>
      <geom name="front_post_left" class="frame" fromto="0.58 0.22 0.03 0.36 0.21 0.6" mass="0.55"/>
      <geom name="front_post_right" class="frame" fromto="0.58 -0.22 0.03 0.36 -0.21 0.6" mass="0.55"/>
      <geom name="top_rail_left" class="frame" fromto="0.36 0.21 0.6 -0.046 0.21 0.6" mass="0.35"/>
      <geom name="top_rail_right" class="frame" fromto="0.36 -0.21 0.6 -0.046 -0.21 0.6" mass="0.35"/>
      <geom name="seat_rail_left" class="frame" fromto="-0.032 0.21 0.42 0.43 0.21 0.42" mass="0.25"/>
      <geom name="seat_rail_right" class="frame" fromto="-0.032 -0.21 0.42 0.43 -0.21 0.42" mass="0.25"/>
      <geom name="seat_tube" class="frame" fromto="-0.032 0.21 0.42 -0.032 -0.21 0.42" mass="0.2"/>
      <geom name="seat" class="visual" type="box" pos="0.2 0 0.445" size="0.2 0.2 0.015" mass="1"/>
      <geom name="backrest" class="visual" type="box" pos="-0.045 0 0.56" size="0.012 0.2 0.04"
        mass="0.15"/>
      <geom name="basket" class="visual" type="box" pos="0.22 0 0.27" size="0.14 0.17 0.09" mass="0.4"
        rgba="0.3 0.4 0.3 1"/>
      <geom name="electronics" class="visual" type="box" pos="0.12 0 0.04" size="0.08 0.1 0.04"
        mass="1.2" rgba="0.2 0.2 0.25 1"/>
      <geom name="brake_unit_left" class="visual" type="cylinder" pos="0 0.2 0" zaxis="0 1 0"
        size="0.04 0.01" mass="0.3"/>
      <geom name="brake_unit_right" class="visual" type="cylinder" pos="0 -0.2 0" zaxis="0 1 0"
        size="0.04 0.01" mass="0.3"/>
      <geom name="head_tube_left" class="visual" type="cylinder" pos="0.58 0.22 0.03" size="0.015 0.025"
        mass="0.1"/>
      <geom name="head_tube_right" class="visual" type="cylinder" pos="0.58 -0.22 0.03" size="0.015 0.025"
        mass="0.1"/>

      <body name="rear_wheel_left" pos="0 0.25 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0013167 0.0025 0.0013167"/>
        <joint name="rear_wheel_left_joint" class="wheel"/>
        <geom name="rear_wheel_left" class="wheel"/>
        <geom class="tyre" size="0.1 0.02"/>
        <geom class="visual" type="box" size="0.085 0.021 0.01" rgba="0.7 0.7 0.7 1"/>
      </body>
      <body name="rear_wheel_right" pos="0 -0.25 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0013167 0.0025 0.0013167"/>
        <joint name="rear_wheel_right_joint" class="wheel"/>
        <geom name="rear_wheel_right" class="wheel"/>
        <geom class="tyre" size="0.1 0.02"/>
        <geom class="visual" type="box" size="0.085 0.021 0.01" rgba="0.7 0.7 0.7 1"/>
      </body>

      <!-- Swivel casters: the swivel axis (z) leads the caster wheel hinge (y) by a 0.04 m trail. -->
      <body name="caster_fork_left" pos="0.58 0.22 0">
        <joint name="caster_swivel_left_joint" class="caster"/>
        <geom name="caster_fork_left" class="visual" type="box" pos="-0.02 0 -0.005" size="0.03 0.012 0.006"
          mass="0.12"/>
        <body name="caster_wheel_left" pos="-0.04 0 -0.025">
          <joint name="caster_wheel_left_joint" class="caster_wheel"/>
          <geom name="caster_wheel_left" class="caster_wheel"/>
          <geom class="tyre" size="0.075 0.012"/>
        </body>
      </body>
      <body name="caster_fork_right" pos="0.58 -0.22 0">
        <joint name="caster_swivel_right_joint" class="caster"/>
        <geom name="caster_fork_right" class="visual" type="box" pos="-0.02 0 -0.005" size="0.03 0.012 0.006"
          mass="0.12"/>
        <body name="caster_wheel_right" pos="-0.04 0 -0.025">
          <joint name="caster_wheel_right_joint" class="caster_wheel"/>
          <geom name="caster_wheel_right" class="caster_wheel"/>
          <geom class="tyre" size="0.075 0.012"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Holding brakes: joint locks, engaged at run time through data.eq_active at the wheel's
       current angle (the plant writes eq_data[0]). -->
  <equality>
    <joint name="hold_left" joint1="rear_wheel_left_joint" active="false" solref="0.005 1"/>
    <joint name="hold_right" joint1="rear_wheel_right_joint" active="false" solref="0.005 1"/>
  </equality>

  <actuator>
    <damper name="brake_left" class="brake" joint="rear_wheel_left_joint"/>
    <damper name="brake_right" class="brake" joint="rear_wheel_right_joint"/>
  </actuator>

  <keyframe>
    <!-- At rest on the floor: chassis height and pitch settled under gravity (contact
         penetration 0.13 mm at the rear wheels, 0.25 mm at the casters), all joints at zero. -->
    <key name="home" qpos="0 0 0.0998691 1 0 0.00011376 0  0 0  0 0  0 0"/>
  </keyframe>

  <sensor>
    <jointpos name="encoder_left" joint="rear_wheel_left_joint"/>
    <jointpos name="encoder_right" joint="rear_wheel_right_joint"/>
    <jointvel name="wheel_speed_left" joint="rear_wheel_left_joint"/>
    <jointvel name="wheel_speed_right" joint="rear_wheel_right_joint"/>
    <accelerometer name="imu_accel" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
  </sensor>
</mujoco>
