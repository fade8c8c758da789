<!-- A three-joint planar arm in the vertical x-z plane, chosen for armrl (not a product):
     three hinges about y, links of 0.5, 0.4 and 0.3 m along x at q = 0, each a uniform solid
     cylinder of radius 0.03 m with masses 4, 3 and 2 kg (about what solid aluminium, 2.7 t/m³,
     weighs at that size), its centre of mass at mid-length and its inertia about it
     m (3 r² + l²) / 12 across the rod and m r² / 2 along it. Viscous joint damping 0.5, 0.3,
     0.1 N·m·s/rad, rotor inertias (armature) 0.02, 0.01, 0.005 kg·m², joint limits
     +-2.9 rad, motor torque limits 100, 60 and 30 N·m (enough to hold the arm outstretched
     against gravity: 4·0.25·9.81 + 3·0.65·9.81 + 2·1.05·9.81 = 49 N·m at joint 1).
     Gravity along -z, in the plane of motion. The tip is the site "tip" at the end of link 3.
     planar3.urdf is the same arm as a URDF (without the armature, which URDF cannot express). -->
<mujoco model="planar3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 1 0" range="-2.9 2.9" damping="0.5" armature="0.02"/>
      <inertial pos="0.25 0 0" mass="4" diaginertia="0.0018 0.08423333333333333 0.08423333333333333"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 1 0" range="-2.9 2.9" damping="0.3" armature="0.01"/>
        <inertial pos="0.2 0 0" mass="3" diaginertia="0.00135 0.040675 0.040675"/>
        <body name="link3" pos="0.4 0 0">
          <joint name="q3" type="hinge" axis="0 1 0" range="-2.9 2.9" damping="0.1"
                 armature="0.005"/>
          <inertial pos="0.15 0 0" mass="2" diaginertia="0.0009 0.01545 0.01545"/>
          <site name="tip" pos="0.3 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="q1" ctrlrange="-100 100"/>
    <motor name="tau2" joint="q2" ctrlrange="-60 60"/>
    <motor name="tau3" joint="q3" ctrlrange="-30 30"/>
  </actuator>
</mujoco>
