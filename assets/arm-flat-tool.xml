<!--
  ForceLab scene II: the same Panda-like 7-DOF torque-controlled arm and wrist
  force/torque sensor as arm-contact-table.xml, with a flat square tool that
  stands on four small spherical feet (one well-defined contact per corner).
  Frames, signs and units: see assets/README.md ("Frames & conventions", flat tool).
-->
<mujoco model="arm-flat-tool">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" gravity="0 0 -9.81"/>

  <visual>
    <quality shadowsize="0"/>
    <global offwidth="640" offheight="480" azimuth="110" elevation="-28"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>

  <default>
    <!-- Only the four feet and the table collide, through the explicit <pair>s below. -->
    <geom contype="0" conaffinity="0"/>
    <default class="arm">
      <joint type="hinge" axis="0 0 1" damping="0.1" armature="0.1"/>
      <geom type="capsule" rgba="0.92 0.92 0.95 1"/>
      <default class="arm/joint_housing">
        <geom type="cylinder" rgba="0.3 0.3 0.33 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.28 0.32" rgb2="0.2 0.23 0.27"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="table" rgba="0.55 0.42 0.3 1"/>
    <material name="probe" rgba="0.2 0.45 0.8 1"/>
    <material name="tool" rgba="0.85 0.55 0.2 1"/>
    <material name="foot" rgba="0.9 0.3 0.2 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.6 -0.6 2.0" dir="-0.3 0.3 -1" castshadow="false"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="floor"/>

    <!-- Table: its top surface is at z = 0.40 m. -->
    <body name="table" pos="0.6 0 0.2">
      <geom name="table" type="box" size="0.25 0.35 0.2" material="table"/>
    </body>

    <body name="link0" childclass="arm">
      <geom class="arm/joint_housing" size="0.07 0.07" pos="0 0 0.07"/>
      <body name="link1" pos="0 0 0.333">
        <inertial mass="4.97" pos="0.0039 0.0021 -0.0476" diaginertia="0.703 0.707 0.0091"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom fromto="0 0 -0.19 0 0 -0.02" size="0.06"/>
        <body name="link2" quat="0.7071068 -0.7071068 0 0">
          <inertial mass="0.647" pos="-0.0031 -0.0287 0.0035" diaginertia="0.0080 0.0281 0.0260"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom class="arm/joint_housing" size="0.06 0.06"/>
          <geom fromto="0 -0.03 0 0 -0.17 0" size="0.055"/>
          <body name="link3" pos="0 -0.316 0" quat="0.7071068 0.7071068 0 0">
            <inertial mass="3.229" pos="0.0275 0.0393 -0.0665" diaginertia="0.0372 0.0362 0.0108"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom fromto="0 0 -0.15 0 0 -0.03" size="0.055"/>
            <geom fromto="0 0 0 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="0.7071068 0.7071068 0 0">
              <inertial mass="3.588" pos="-0.0532 0.1044 0.0275" diaginertia="0.0259 0.0196 0.0283"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom class="arm/joint_housing" size="0.055 0.06"/>
              <geom fromto="0 0 0 -0.0825 0.05 0" size="0.05"/>
              <geom fromto="-0.0825 0.05 0 -0.0825 0.18 0" size="0.05"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.7071068 -0.7071068 0 0">
                <inertial mass="1.226" pos="-0.0120 0.0411 -0.0384" diaginertia="0.0355 0.0295 0.0086"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom fromto="0 0 -0.2 0 0 -0.03" size="0.045"/>
                <body name="link6" quat="0.7071068 0.7071068 0 0">
                  <inertial mass="1.667" pos="0.0601 -0.0141 -0.0105" diaginertia="0.0020 0.0044 0.0054"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom class="arm/joint_housing" size="0.05 0.05"/>
                  <geom fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" quat="0.7071068 0.7071068 0 0">
                    <inertial mass="0.735" pos="0.0105 -0.0043 0.0616" diaginertia="0.0125 0.0100 0.0048"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom class="arm/joint_housing" size="0.045 0.04" pos="0 0 0.06"/>
                    <!-- The tool: rigidly mounted on the flange, 0.107 m along link7's z. -->
                    <body name="probe" pos="0 0 0.107">
                      <!-- The F/T sensor site sits on the flange, between link7 and the tool. -->
                      <site name="ft_sensor" size="0.012" rgba="0.9 0.8 0.1 1"/>
                      <inertial mass="0.40" pos="0 0 0.035" diaginertia="0.00035 0.00035 0.00020"/>
                      <geom name="sensor_housing" type="cylinder" size="0.035 0.01" pos="0 0 0.01" material="probe"/>
                      <geom name="probe_rod" type="cylinder" size="0.012 0.04" pos="0 0 0.055" material="probe"/>
                      <!-- end_effector: its origin is the tool's centre, in the plane of the four feet's centres. -->
                      <body name="end_effector" pos="0 0 0.1">
                        <inertial mass="0.10" pos="0 0 0" diaginertia="0.00011 0.00011 0.00021"/>
                        <geom name="tool_plate" type="box" size="0.04 0.04 0.004" pos="0 0 -0.004" material="tool"/>
                        <!-- Feet at the corners of a 6 cm square, in the tool frame; numbered counter-clockwise
                             about the tool's +z axis starting at (+x, +y). -->
                        <geom name="foot1" type="sphere" size="0.005" pos="0.03 0.03 0" mass="0" material="foot"/>
                        <geom name="foot2" type="sphere" size="0.005" pos="-0.03 0.03 0" mass="0" material="foot"/>
                        <geom name="foot3" type="sphere" size="0.005" pos="-0.03 -0.03 0" mass="0" material="foot"/>
                        <geom name="foot4" type="sphere" size="0.005" pos="0.03 -0.03 0" mass="0" material="foot"/>
                        <site name="tool_center" size="0.002" rgba="1 1 1 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair name="foot1_table" geom1="foot1" geom2="table" condim="3" friction="0.25 0.25"
          solref="0.004 1" solimp="0 0.95 0.001 0.5 2"/>
    <pair name="foot2_table" geom1="foot2" geom2="table" condim="3" friction="0.25 0.25"
          solref="0.004 1" solimp="0 0.95 0.001 0.5 2"/>
    <pair name="foot3_table" geom1="foot3" geom2="table" condim="3" friction="0.25 0.25"
          solref="0.004 1" solimp="0 0.95 0.001 0.5 2"/>
    <pair name="foot4_table" geom1="foot4" geom2="table" condim="3" friction="0.25 0.25"
          solref="0.004 1" solimp="0 0.95 0.001 0.5 2"/>
  </contact>

  <actuator>
    <motor name="joint1" joint="joint1" gear="1" ctrlrange="-87 87"/>
    <motor name="joint2" joint="joint2" gear="1" ctrlrange="-87 87"/>
    <motor name="joint3" joint="joint3" gear="1" ctrlrange="-87 87"/>
    <motor name="joint4" joint="joint4" gear="1" ctrlrange="-87 87"/>
    <motor name="joint5" joint="joint5" gear="1" ctrlrange="-12 12"/>
    <motor name="joint6" joint="joint6" gear="1" ctrlrange="-12 12"/>
    <motor name="joint7" joint="joint7" gear="1" ctrlrange="-12 12"/>
  </actuator>

  <keyframe>
    <!-- Tool centre 6 cm above the table, 0.45 m in front of the base, tool flat and facing down
         (end_effector z axis = world -z, x axis = world +x). -->
    <key name="home" qpos="0.118711 -0.351422 -0.100459 -2.10914 -0.035153 1.759235 0.030941"/>
  </keyframe>

  <sensor>
    <force name="ee_force" site="ft_sensor"/>
    <torque name="ee_torque" site="ft_sensor"/>
  </sensor>
</mujoco>
