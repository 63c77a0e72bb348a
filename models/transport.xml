<!-- Transport scene: terrain heightfield, the carried box, and a world-fixed reference frame.
     Robots (robot.xml) are attached to the box's corners by testbed.world. -->
<mujoco model="transport">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 -3.721"/>
  <size memory="16M"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="2048"/>
    <map znear="0.01" zfar="2000"/>
  </visual>

  <default>
    <!-- Frictionless contacts (condim 1 on every geom): the velocity actuators alone move the
         team, so the box follows the least-squares rigid-body motion of the commands. -->
    <geom condim="1" friction="0 0 0"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2"/>
    </default>
  </default>

  <asset>
    <!-- size and elevation data are set by testbed.world from the scenario's map -->
    <hfield name="terrain" nrow="3" ncol="3" size="1 1 1 1"/>
    <texture name="terrain_tex" type="2d" builtin="checker" rgb1="0.62 0.45 0.33"
             rgb2="0.58 0.42 0.31" width="512" height="512"/>
    <material name="terrain_mat" texture="terrain_tex" texrepeat="1 1" texuniform="false"/>
    <material name="box_mat" rgba="0.85 0.85 0.9 1"/>
    <material name="target_mat" rgba="0.1 0.8 0.2 0.5"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 100" dir="0.3 0.2 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="terrain" type="hfield" hfield="terrain" material="terrain_mat" contype="1"
          conaffinity="1"/>
    <!-- world-fixed frame: the velocity actuators' reference, so commands are world x / y -->
    <site name="world_frame" pos="0 0 0" size="0.01" group="4"/>
    <camera name="top" mode="fixed" pos="0 0 150" xyaxes="1 0 0 0 1 0"/>

    <body name="box" pos="0 0 1">
      <freejoint name="box_joint"/>
      <!-- The box is carried above the terrain: only the robots touch the ground. -->
      <geom name="box_geom" type="box" size="1 1 0.15" mass="20" material="box_mat"
            contype="0" conaffinity="0"/>
      <site name="box_center" pos="0 0 0" size="0.05" group="4"/>
      <camera name="chase" mode="trackcom" pos="-12 -12 10" xyaxes="1 -1 0 0.45 0.45 0.77"/>
    </body>
  </worldbody>
</mujoco>
