<!-- hand kdh, written by kdh-plan export; SI units (m, rad, N, N*m); the palm body is the hand frame -->
<mujoco model="kdh">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="palm">
      <body name="finger_1_base" pos="0 0.05 -0.08" quat="0.5 -0.5 0.5 0.5">
        <body name="finger_1_link1" pos="0 0 0" quat="1.0 0 0 0">
          <joint name="finger_1_joint1" type="hinge" axis="0 0 1.0" limited="true" range="-1.5707963267948966 1.5707963267948966" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
          <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
          <body name="finger_1_link2" pos="0.02 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="finger_1_joint2" type="hinge" axis="0 0 1.0" limited="true" range="-2.0943951023931953 2.0943951023931953" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
            <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
            <body name="finger_1_link3" pos="0.055 0 0" quat="1.0 0 0 0">
              <joint name="finger_1_joint3" type="hinge" axis="0 0 1.0" limited="true" range="-2.6179938779914944 2.6179938779914944" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
              <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
              <body name="finger_1_tip" pos="0.054 0 0" quat="1.0 0 0 0">
                <geom name="finger_1_tip_sphere" type="sphere" size="0.01" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="finger_2_base" pos="-0.04330127018922194 -0.024999999999999998 -0.08" quat="0.18301270189221927 0.6830127018922194 0.18301270189221927 -0.6830127018922193">
        <body name="finger_2_link1" pos="0 0 0" quat="1.0 0 0 0">
          <joint name="finger_2_joint1" type="hinge" axis="0 0 1.0" limited="true" range="-1.5707963267948966 1.5707963267948966" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
          <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
          <body name="finger_2_link2" pos="0.02 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="finger_2_joint2" type="hinge" axis="0 0 1.0" limited="true" range="-2.0943951023931953 2.0943951023931953" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
            <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
            <body name="finger_2_link3" pos="0.055 0 0" quat="1.0 0 0 0">
              <joint name="finger_2_joint3" type="hinge" axis="0 0 1.0" limited="true" range="-2.6179938779914944 2.6179938779914944" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
              <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
              <body name="finger_2_tip" pos="0.054 0 0" quat="1.0 0 0 0">
                <geom name="finger_2_tip_sphere" type="sphere" size="0.01" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="finger_3_base" pos="0.04330127018922194 -0.024999999999999998 -0.08" quat="0.6830127018922194 0.18301270189221927 0.6830127018922193 -0.18301270189221927">
        <body name="finger_3_link1" pos="0 0 0" quat="1.0 0 0 0">
          <joint name="finger_3_joint1" type="hinge" axis="0 0 1.0" limited="true" range="-1.5707963267948966 1.5707963267948966" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
          <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
          <body name="finger_3_link2" pos="0.02 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="finger_3_joint2" type="hinge" axis="0 0 1.0" limited="true" range="-2.0943951023931953 2.0943951023931953" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
            <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
            <body name="finger_3_link3" pos="0.055 0 0" quat="1.0 0 0 0">
              <joint name="finger_3_joint3" type="hinge" axis="0 0 1.0" limited="true" range="-2.6179938779914944 2.6179938779914944" actuatorfrclimited="true" actuatorfrcrange="-1.5 1.5"/>
              <inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>
              <body name="finger_3_tip" pos="0.054 0 0" quat="1.0 0 0 0">
                <geom name="finger_3_tip_sphere" type="sphere" size="0.01" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
