<mujoco model="hexapod">
  <!-- Generated from constants.py by the module hexapod_description.assets; do not edit. Regenerate with its write option (see its help). -->
  <compiler angle="radian" autolimits="true" />
  <option timestep="0.005" integrator="implicitfast" />
  <asset>
    <material name="printed" rgba="0.85 0.85 0.8 1" />
    <material name="servo" rgba="0.15 0.15 0.17 1" />
    <material name="rubber" rgba="0.05 0.05 0.05 1" />
    <material name="deck" rgba="0.1 0.35 0.2 1" />
    <material name="collision" rgba="0.9 0.4 0.1 0.4" />
  </asset>
  <default>
    <default class="hexapod">
      <geom contype="0" conaffinity="0" group="2" material="printed" />
      <joint type="hinge" armature="0.01" damping="0.02" frictionloss="0.1" />
      <motor ctrllimited="true" ctrlrange="-3.8 3.8" />
      <site group="4" rgba="0.9 0.2 0.2 0.5" />
      <default class="base">
        <joint axis="0 0 1" range="-0.9 0.9" />
      </default>
      <default class="shoulder">
        <joint axis="0 1 0" range="-1.5 1.5" />
      </default>
      <default class="elbow">
        <joint axis="0 1 0" range="-1.5 2" />
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="0" group="3" condim="3" density="0" material="collision" />
        <default class="foot">
          <geom type="sphere" size="0.01" pos="0 0 -0.145" friction="1 0.02 0.01" />
        </default>
        <default class="coxa_collision">
          <geom type="capsule" size="0.014" fromto="0.01775 0 0 0.03625 0 0" />
        </default>
        <default class="femur_collision">
          <geom type="capsule" size="0.014" fromto="0 0 0 0.1 0 0" />
        </default>
        <default class="tibia_collision">
          <geom type="capsule" size="0.008" fromto="0 0 0 0 0 -0.125" />
        </default>
      </default>
      <default class="coxa_visual">
        <geom type="box" size="0.02325 0.0207 0.01425" pos="0.027 0 0" mass="0.102" material="servo" />
      </default>
      <default class="femur_visual">
        <geom type="box" size="0.05 0.017 0.01425" pos="0.05 0 0" mass="0.112" />
      </default>
      <default class="tibia_visual">
        <geom type="capsule" size="0.008" fromto="0 0 0 0 0 -0.145" mass="0.04" />
      </default>
      <default class="foot_visual">
        <geom type="sphere" size="0.01" pos="0 0 -0.145" mass="0" material="rubber" />
      </default>
      <default class="foot_site">
        <site type="sphere" size="0.015" pos="0 0 -0.145" />
      </default>
    </default>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 0.1351330669" childclass="hexapod">
      <freejoint name="root" />
      <camera name="track" mode="trackcom" pos="0.7 -0.9 0.5" xyaxes="0.789352 0.613941 0 -0.246564 0.317011 0.915811" />
      <geom name="torso_geom" class="collision" type="box" size="0.15 0.1 0.03" />
      <geom name="torso_visual" type="box" size="0.15 0.1 0.03" mass="2.076" />
      <geom name="deck_visual" type="box" mass="0" material="deck" size="0.1 0.07 0.00993346654" pos="0 0 0.03993346654" />
      <site name="base_link" type="sphere" size="0.005" />
      <site name="imu_link" type="box" size="0.01 0.01 0.005" />
      <body name="lf_coxa" pos="0.15 0.1 0" quat="0.9238795325 0 0 0.3826834324">
        <joint name="lf_base" class="base" />
        <geom name="lf_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="lf_femur" pos="0.04 0 0">
          <joint name="lf_shoulder" class="shoulder" />
          <geom name="lf_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="lf_tibia" pos="0.1 0 0">
            <joint name="lf_elbow" class="elbow" />
            <geom name="lf_tibia_geom" class="tibia_collision" />
            <geom name="lf_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="lf_foot" class="foot_site" />
          </body>
        </body>
      </body>
      <body name="lm_coxa" pos="0 0.1 0" quat="0.7071067812 0 0 0.7071067812">
        <joint name="lm_base" class="base" />
        <geom name="lm_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="lm_femur" pos="0.04 0 0">
          <joint name="lm_shoulder" class="shoulder" />
          <geom name="lm_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="lm_tibia" pos="0.1 0 0">
            <joint name="lm_elbow" class="elbow" />
            <geom name="lm_tibia_geom" class="tibia_collision" />
            <geom name="lm_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="lm_foot" class="foot_site" />
          </body>
        </body>
      </body>
      <body name="lr_coxa" pos="-0.15 0.1 0" quat="0.3826834324 0 0 0.9238795325">
        <joint name="lr_base" class="base" />
        <geom name="lr_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="lr_femur" pos="0.04 0 0">
          <joint name="lr_shoulder" class="shoulder" />
          <geom name="lr_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="lr_tibia" pos="0.1 0 0">
            <joint name="lr_elbow" class="elbow" />
            <geom name="lr_tibia_geom" class="tibia_collision" />
            <geom name="lr_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="lr_foot" class="foot_site" />
          </body>
        </body>
      </body>
      <body name="rf_coxa" pos="0.15 -0.1 0" quat="0.9238795325 0 0 -0.3826834324">
        <joint name="rf_base" class="base" />
        <geom name="rf_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="rf_femur" pos="0.04 0 0">
          <joint name="rf_shoulder" class="shoulder" />
          <geom name="rf_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="rf_tibia" pos="0.1 0 0">
            <joint name="rf_elbow" class="elbow" />
            <geom name="rf_tibia_geom" class="tibia_collision" />
            <geom name="rf_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="rf_foot" class="foot_site" />
          </body>
        </body>
      </body>
      <body name="rm_coxa" pos="0 -0.1 0" quat="0.7071067812 0 0 -0.7071067812">
        <joint name="rm_base" class="base" />
        <geom name="rm_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="rm_femur" pos="0.04 0 0">
          <joint name="rm_shoulder" class="shoulder" />
          <geom name="rm_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="rm_tibia" pos="0.1 0 0">
            <joint name="rm_elbow" class="elbow" />
            <geom name="rm_tibia_geom" class="tibia_collision" />
            <geom name="rm_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="rm_foot" class="foot_site" />
          </body>
        </body>
      </body>
      <body name="rr_coxa" pos="-0.15 -0.1 0" quat="0.3826834324 0 0 -0.9238795325">
        <joint name="rr_base" class="base" />
        <geom name="rr_coxa_geom" class="coxa_collision" />
        <geom class="coxa_visual" />
        <body name="rr_femur" pos="0.04 0 0">
          <joint name="rr_shoulder" class="shoulder" />
          <geom name="rr_femur_geom" class="femur_collision" />
          <geom class="femur_visual" />
          <body name="rr_tibia" pos="0.1 0 0">
            <joint name="rr_elbow" class="elbow" />
            <geom name="rr_tibia_geom" class="tibia_collision" />
            <geom name="rr_foot_geom" class="foot" />
            <geom class="tibia_visual" />
            <geom class="foot_visual" />
            <site name="rr_foot" class="foot_site" />
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="lf_base" joint="lf_base" class="hexapod" />
    <motor name="lf_shoulder" joint="lf_shoulder" class="hexapod" />
    <motor name="lf_elbow" joint="lf_elbow" class="hexapod" />
    <motor name="lm_base" joint="lm_base" class="hexapod" />
    <motor name="lm_shoulder" joint="lm_shoulder" class="hexapod" />
    <motor name="lm_elbow" joint="lm_elbow" class="hexapod" />
    <motor name="lr_base" joint="lr_base" class="hexapod" />
    <motor name="lr_shoulder" joint="lr_shoulder" class="hexapod" />
    <motor name="lr_elbow" joint="lr_elbow" class="hexapod" />
    <motor name="rf_base" joint="rf_base" class="hexapod" />
    <motor name="rf_shoulder" joint="rf_shoulder" class="hexapod" />
    <motor name="rf_elbow" joint="rf_elbow" class="hexapod" />
    <motor name="rm_base" joint="rm_base" class="hexapod" />
    <motor name="rm_shoulder" joint="rm_shoulder" class="hexapod" />
    <motor name="rm_elbow" joint="rm_elbow" class="hexapod" />
    <motor name="rr_base" joint="rr_base" class="hexapod" />
    <motor name="rr_shoulder" joint="rr_shoulder" class="hexapod" />
    <motor name="rr_elbow" joint="rr_elbow" class="hexapod" />
  </actuator>
  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu_link" />
    <gyro name="imu_gyro" site="imu_link" />
    <accelerometer name="imu_accel" site="imu_link" />
    <touch name="lf_foot_touch" site="lf_foot" />
    <touch name="lm_foot_touch" site="lm_foot" />
    <touch name="lr_foot_touch" site="lr_foot" />
    <touch name="rf_foot_touch" site="rf_foot" />
    <touch name="rm_foot_touch" site="rm_foot" />
    <touch name="rr_foot_touch" site="rr_foot" />
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 0.1351330669 1 0 0 0 0 -0.2 0.2 0 -0.2 0.2 0 -0.2 0.2 0 -0.2 0.2 0 -0.2 0.2 0 -0.2 0.2" ctrl="0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0" />
  </keyframe>
</mujoco>
