<!-- Universal Robots UR5e, six hinges, built from the manufacturer's published numbers.
     Kinematics and inertial parameters: Universal Robots, "DH parameters for calculations of
     kinematics and dynamics" (universal-robots.com/articles/ur/application-installation/
     dh-parameters-for-calculations-of-kinematics-and-dynamics/), UR5e: standard DH
         a     = 0, -0.425, -0.3922, 0, 0, 0                          [m]
         d     = 0.1625, 0, 0, 0.1333, 0.0997, 0.0996                 [m]
         alpha = pi/2, 0, 0, pi/2, -pi/2, 0                           [rad]
         mass  = 3.761, 8.058, 2.846, 1.37, 1.3, 0.365                [kg]
     and each link's centre of mass in its DH frame i (the <inertial pos> below).
     UR does not publish inertia tensors. The diagonal inertias about the centres of mass are
     those of Universal Robots' ROS description (Universal_Robots_ROS2_Description, ur5e
     physical_parameters.yaml: uniform cylinders of the published masses), with the cylinder's
     axis along the link (DH x) for links 2 and 3 and along the link's own joint axis for the
     others. Joint ranges +-2 pi (the elbow +-pi) and torque limits 150 N·m (base, shoulder,
     elbow) and 28 N·m (wrists): UR's "Max. joint torques" article and the same ROS description.
     Joint damping and rotor inertia are not published: 0.
     Layout: body "link{i}" carries joint i about its z axis (DH frame i-1 turned by q_i); its
     welded child "dh{i}" is DH frame i, at (a_i, 0, d_i) turned by alpha_i about x, and holds
     link i's mass. The tip is the site "flange" at the origin of DH frame 6. -->
<mujoco model="ur5e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="shoulder_pan" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
      <body name="dh1" pos="0 0 0.1625" quat="0.7071067811865476 0.7071067811865476 0 0">
        <inertial pos="0 -0.02561 0.00193" mass="3.761"
                  diaginertia="0.01043677082529 0.0067698 0.01043677082529"/>
        <body name="link2">
          <joint name="shoulder_lift" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
          <body name="dh2" pos="-0.425 0 0">
            <inertial pos="0.2125 0 0.11336" mass="8.058"
                      diaginertia="0.0145044 0.128541836083245 0.128541836083245"/>
            <body name="link3">
              <joint name="elbow" type="hinge" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
              <body name="dh3" pos="-0.3922 0 0">
                <inertial pos="0.15 0 0.0265" mass="2.846"
                          diaginertia="0.0051228 0.03904256026963631 0.03904256026963631"/>
                <body name="link4">
                  <joint name="wrist_1" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
                  <body name="dh4" pos="0 0 0.1333" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <inertial pos="0 -0.0018 0.01634" mass="1.37"
                              diaginertia="0.0028769988492 0.002466 0.0028769988492"/>
                    <body name="link5">
                      <joint name="wrist_2" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
                      <body name="dh5" pos="0 0 0.0997" quat="0.7071067811865476 -0.7071067811865476 0 0">
                        <inertial pos="0 0.0018 0.01634" mass="1.3"
                                  diaginertia="0.002729998908 0.00234 0.002729998908"/>
                        <body name="link6">
                          <joint name="wrist_3" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
                          <body name="dh6" pos="0 0 0.0996">
                            <inertial pos="0 0 -0.001159" mass="0.365"
                                      diaginertia="0.00019212345231725498 0.00019212345231725498 0.000256640625"/>
                            <site name="flange"/>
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
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan" ctrlrange="-150 150"/>
    <motor name="shoulder_lift" joint="shoulder_lift" ctrlrange="-150 150"/>
    <motor name="elbow" joint="elbow" ctrlrange="-150 150"/>
    <motor name="wrist_1" joint="wrist_1" ctrlrange="-28 28"/>
    <motor name="wrist_2" joint="wrist_2" ctrlrange="-28 28"/>
    <motor name="wrist_3" joint="wrist_3" ctrlrange="-28 28"/>
  </actuator>
</mujoco>
