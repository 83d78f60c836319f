<!--
  The two-link elbow arm of the paper's case study (Section 7, Table 1) in MJCF. SI units;
  angles in radians (MJCF's default is degrees). Joints rotate about z, links lie along x.
  Link i: length 1 m, centre of mass at 0.5 m on its x axis; only izz (the third diagonal
  moment, I_i of Eqs. 38-40) enters the planar dynamics. Gravity is set in robot.yaml.
-->
<mujoco model="elbow">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base_link">
      <geom name="base" type="cylinder" size="0.06 0.04" rgba="0.35 0.35 0.35 1"/>
      <!-- q1: l1 = 1 m, lc1 = 0.5 m, m1 = 15 kg, I1 = 5 kg·m² -->
      <body name="link1">
        <joint name="joint1" type="hinge" axis="0 0 1" limited="true"
               range="-6.283185307179586 6.283185307179586"/>
        <inertial pos="0.5 0 0" mass="15" diaginertia="0.5 5 5"/>
        <geom name="link1" type="box" pos="0.5 0 0" size="0.5 0.03 0.02"
              rgba="0.2 0.4 0.8 1"/>
        <!-- q2: l2 = 1 m, lc2 = 0.5 m, m2 = 6 kg, I2 = 2 kg·m² -->
        <body name="link2" pos="1 0 0">
          <joint name="joint2" type="hinge" axis="0 0 1" limited="true"
                 range="-6.283185307179586 6.283185307179586"/>
          <inertial pos="0.5 0 0" mass="6" diaginertia="0.2 2 2"/>
          <geom name="link2" type="box" pos="0.5 0 0.04" size="0.5 0.025 0.015"
                rgba="0.95 0.55 0.15 1"/>
          <!-- the task point X of Eq. (49): the tip of link 2 -->
          <site name="tip" pos="1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
