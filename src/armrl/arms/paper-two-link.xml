<!-- The paper's planar two-link SCARA (Song & Sun, Sec. 4, eqs. 13-15) as armrl models it in
     armrl.sim.dynamics with ArmParams' defaults: two point masses, m1 = 15 kg at the elbow (the
     end of link 1, l1 = 0.4 m) and m2 = 3 kg at the tip (the end of link 2, l2 = 0.3 m), no load,
     no joint friction (b1 = b2 = 0), unlimited motor torques. Both joints are hinges about z,
     theta1 from the x axis, theta2 relative to link 1.
     The arm moves in the horizontal x-y plane; gravity is along -z, perpendicular to the plane,
     so it does no work on the arm (eq. 13 has no gravity term).
     MuJoCo refuses a body without rotational inertia: each point mass carries 1e-14 kg·m² about
     each axis, 4e-14 of M22 = m2 l2² (the analytic model is matched to 1e-12). -->
<mujoco model="paper-two-link">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="theta1" type="hinge" axis="0 0 1"/>
      <inertial pos="0.4 0 0" mass="15" diaginertia="1e-14 1e-14 1e-14"/>
      <body name="link2" pos="0.4 0 0">
        <joint name="theta2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.3 0 0" mass="3" diaginertia="1e-14 1e-14 1e-14"/>
        <site name="tip" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="theta1"/>
    <motor name="tau2" joint="theta2"/>
  </actuator>
</mujoco>
