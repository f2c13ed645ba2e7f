<mujoco model="aukes2014-pinch">
  <compiler angle="radian"/>

  <option timestep="0.0002" impratio="10" gravity="0 0 0" integrator="implicitfast" cone="elliptic" noslip_iterations="20"/>

  <size nkey="1"/>

  <worldbody>
    <geom name="palm" size="0.3 0.3 0.01" quat="0.707107 -0.707107 0 0" type="plane" contype="0" conaffinity="0"/>
    <body name="object" pos="0 0.09 0">
      <geom name="object" size="0.02 0.05" type="capsule" contype="0" conaffinity="0" rgba="0.8 0.6 0.2 1" mass="0.01"/>
    </body>
    <body name="f0_phalanx1" pos="0.033 0 0">
      <joint name="f0_q1" solreflimit="0.002" solimplimit="0.9999 0.9999" stiffness="0.063" range="0 2.0944" springref="-0.698132" armature="1e-05" damping="0.0143514"/>
      <geom name="f0_capsule1" size="0.01 0.0285" pos="0.0285 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.4 0.4 0.45 1" mass="0.01"/>
      <body name="f0_phalanx2" pos="0.057 0 0">
        <joint name="f0_q2" solreflimit="0.002" solimplimit="0.9999 0.9999" stiffness="0.063" range="-0.349066 1.74533" springref="-1.0472" armature="1e-05" damping="0.00692205"/>
        <geom name="f0_capsule2" size="0.01 0.02" pos="0.02 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.4 0.4 0.45 1" mass="0.01"/>
        <body name="f0_phalanx3" pos="0.04 0 0">
          <joint name="f0_q3" solreflimit="0.002" solimplimit="0.9999 0.9999" stiffness="0.063" range="0 1.74533" springref="-0.698132" armature="1e-05" damping="0.00371232"/>
          <geom name="f0_capsule3" size="0.01 0.014" pos="0.014 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.4 0.4 0.45 1" mass="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair geom1="palm" geom2="object" name="object_palm" condim="1" friction="0 0 0 0 0" solref="0.001" solimp="0.99 0.999 0.0001"/>
    <pair geom1="object" geom2="f0_capsule1" name="object_f0_capsule1" condim="1" friction="0 0 0 0 0" solref="0.001" solimp="0.99 0.999 0.0001"/>
    <pair geom1="object" geom2="f0_capsule2" name="object_f0_capsule2" condim="1" friction="0 0 0 0 0" solref="0.001" solimp="0.99 0.999 0.0001"/>
    <pair geom1="object" geom2="f0_capsule3" name="object_f0_capsule3" condim="1" friction="0 0 0 0 0" solref="0.001" solimp="0.99 0.999 0.0001"/>
  </contact>

  <tendon>
    <fixed name="f0_tendon" springlength="-0.0196175">
      <joint joint="f0_q1" coef="0.012"/>
      <joint joint="f0_q2" coef="0.0084"/>
      <joint joint="f0_q3" coef="0.0035"/>
    </fixed>
  </tendon>

  <actuator>
    <general name="f0_tendon_force" tendon="f0_tendon" ctrlrange="0 1000"/>
  </actuator>

  <custom>
    <numeric name="f0_brake_limit_Nm" size="3" data="0.3 0.15 0.08"/>
  </custom>

  <keyframe>
    <key name="open" qpos="0 -0.349066 0" ctrl="25"/>
  </keyframe>
</mujoco>
