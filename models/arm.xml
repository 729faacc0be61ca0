<!--
  Two-link "goalkeeper" arm of the thesis (section 6-7-2, Table 6-3), moving in a horizontal
  plane and driven through servo gearboxes with very high friction and backlash.

  Coordinates: hinge axes along +z, gravity along −z, so gravity does no work (qfrc_bias = 0
  at rest). ψ1 is link 1's angle from the x axis, ψ2 link 2's angle relative to link 1;
  (0, 0) is the arm stretched along +x, the task's goal.

  Construction (per joint i):
    link_i  the link, on hinge psi_i (the observed joint angle): range ±1.2 rad mechanical
            stops (the task's operating range; leaving it ends a trial), small bearing friction.
    rotor_i the servo output shaft, a massless body on its own coaxial hinge motor_i. It carries
            the torque actuator, the reflected rotor inertia (armature) and the gearbox
            friction (Coulomb frictionloss + viscous damping).
    gap_i   a fixed tendon psi_i − motor_i limited to [−δ, δ]: the gearbox backlash. Inside
            the gap the link is free of the motor; at either end the limit constraint couples
            them. Reversing the torque therefore moves the rotor through 2δ before the link
            follows (tests/test_arm_model.py). δ is set by lrsel.variants (MjSpec edit).

  Parameter choices (Table 6-3 where it is legible, reasoning where it is not):
    * l1 = l2 = 0.1 m, m1 = 0.125 kg, m2 = 0.05 kg, centres of mass at 0.04 m and 0.06 m from
      each link's own joint (Table 6-3).
    * Link inertia about the centre of mass. Table 6-3's row reads "0.074" and "1.2·10⁴" kg m²,
      which is impossible for a 0.1 m, 0.1 kg link (the exponents were lost). We use the
      thin-rod value m l²/12: I1 = 1.0417e-4, I2 = 4.1667e-5 kg m² about z; the same order of
      magnitude as the table's mantissas read as 7.4·10⁻⁵ and 1.2·10⁻⁴.
    * Reflected rotor inertia, armature 3.0e-3 kg m² per servo: a coreless servo motor has a
      rotor inertia of order 1e-7 kg m² behind a gear train of about 1:190 (Dynamixel class),
      1e-7 · 190² ≈ 3.6e-3 kg m². It dominates the link inertia, as it does on real servos.
    * "Very high" gearbox friction: Coulomb 0.03 N m (30 % of the 0.1 N m torque limit) and
      viscous 0.08 N m s, so the steady speed at full torque is (0.1 − 0.03)/0.08 ≈ 0.9 rad/s,
      matching the ±0.8 rad/s velocity range of the thesis' critic grid (Table 6-4).
      Link bearings add 0.002 N m Coulomb friction.
    * Backlash half-width δ = 0.01 rad (a 1.1° total gap, typical of a hobby-servo spur train).
    * Friction is a soft constraint in MuJoCo; with its default impedance a joint creeps under
      loads below the friction level. solreffriction/solimpfriction below make it stiff
      (creep < 1e-4 rad/s), so a torque below the friction level leaves the arm at rest.
    * Torque inputs τ1, τ2 ∈ [−0.1, 0.1] N m (Table 6-3, action space).
    * Time step 1 ms, implicitfast: the backlash gap needs ≤ 2 ms to stay crisp (the limit's
      stiffness is capped at 2·timestep).
-->
<mujoco model="two_link_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
    <!-- Gearbox (rotor) hinges: armature 3.0e-3 kg m², Coulomb 0.03 N m, viscous 0.08 N m s. -->
    <default class="gearbox">
      <joint type="hinge" axis="0 0 1" armature="3.0e-3" frictionloss="0.03" damping="0.08"
             solreffriction="0.002 1" solimpfriction="0.9999 0.9999 0.001"/>
    </default>
    <!-- Link hinges: mechanical stops at ±1.2 rad, bearing friction 0.002 N m. -->
    <default class="link">
      <joint type="hinge" axis="0 0 1" range="-1.2 1.2" frictionloss="0.002"
             solreffriction="0.002 1" solimpfriction="0.9999 0.9999 0.001"
             solreflimit="0.002 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1" dir="0 0 -1"/>
    <geom name="base" type="cylinder" size="0.02 0.01" pos="0 0 -0.02" rgba="0.3 0.3 0.3 1"/>

    <body name="rotor1">
      <!-- Massless servo output shaft; its inertia is the joint's armature. -->
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-12 1e-12 1e-12"/>
      <joint name="motor1" class="gearbox"/>
    </body>

    <body name="link1">
      <joint name="psi1" class="link"/>
      <!-- m1 = 0.125 kg, centre of mass 0.04 m, I1 = m1 l1²/12 = 1.0417e-4 kg m² about z. -->
      <inertial pos="0.04 0 0" mass="0.125" diaginertia="1e-6 1.0417e-4 1.0417e-4"/>
      <geom name="link1_geom" type="capsule" fromto="0 0 0 0.1 0 0" size="0.008"
            rgba="0.2 0.4 0.8 1"/>

      <body name="rotor2" pos="0.1 0 0">
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-12 1e-12 1e-12"/>
        <joint name="motor2" class="gearbox"/>
      </body>

      <!-- Elbow at l1 = 0.1 m. -->
      <body name="link2" pos="0.1 0 0">
        <joint name="psi2" class="link"/>
        <!-- m2 = 0.05 kg, centre of mass 0.06 m, I2 = m2 l2²/12 = 4.1667e-5 kg m² about z. -->
        <inertial pos="0.06 0 0" mass="0.05" diaginertia="1e-6 4.1667e-5 4.1667e-5"/>
        <geom name="link2_geom" type="capsule" fromto="0 0 0 0.1 0 0" size="0.006"
              rgba="0.8 0.4 0.2 1"/>
        <site name="tip" pos="0.1 0 0" size="0.005"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Backlash: link angle minus motor angle stays in [−δ, δ], δ = 0.01 rad. -->
    <fixed name="gap1" range="-0.01 0.01" solreflimit="0.002 1">
      <joint joint="psi1" coef="1"/>
      <joint joint="motor1" coef="-1"/>
    </fixed>
    <fixed name="gap2" range="-0.01 0.01" solreflimit="0.002 1">
      <joint joint="psi2" coef="1"/>
      <joint joint="motor2" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- Servo torques τ1, τ2 ∈ [−0.1, 0.1] N m on the gearbox output shafts. -->
    <motor name="tau1" joint="motor1" ctrlrange="-0.1 0.1"/>
    <motor name="tau2" joint="motor2" ctrlrange="-0.1 0.1"/>
  </actuator>
</mujoco>
