<!-- One robot: a point mass with a small contact sphere at the foot of a massless strut, and an
     actuation site at the team's centre-of-mass height (set by testbed.world). -->
<mujoco model="robot">
  <default>
    <geom condim="1" friction="0 0 0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0">
      <!-- the contact point mass -->
      <geom name="foot" type="sphere" size="0.1" mass="10" rgba="0.9 0.4 0.1 1"
            contype="2" conaffinity="1"/>
      <geom name="strut" type="capsule" fromto="0 0 0 0 0 0.5" size="0.03" mass="0"
            rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0" group="2"/>
      <site name="actuation" pos="0 0 0.5" size="0.05" rgba="1 1 0 1"/>
    </body>
  </worldbody>
</mujoco>
