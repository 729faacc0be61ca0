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

  <!-- Visual only: cameras, lights, materials, and geoms that collide with nothing and have
       no mass (the default class above; the world body's geoms are static anyway). Compiled
       with them discarded (MjSpec.discard_visual) the model steps bit for bit the same
       (tests/test_models_visual.py). -->
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="1024"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.72 0.74 0.78" rgb2="0.62 0.64 0.69"
             mark="edge" markrgb="0.55 0.57 0.62" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="20 20" specular="0"/>
    <material name="housing" rgba="0.22 0.23 0.26 1" specular="0.5" shininess="0.5"/>
    <material name="link1" rgba="0.2 0.4 0.8 1" specular="0.5" shininess="0.6"/>
    <material name="link2" rgba="0.85 0.45 0.15 1" specular="0.5" shininess="0.6"/>
    <material name="goal" rgba="0.15 0.6 0.3 0.5"/>
    <material name="stop" rgba="0.75 0.2 0.2 0.45"/>
  </asset>

  <worldbody>
    <!-- "top": looking down the hinge axes (−z), x to the right, y up. -->
    <camera name="top" pos="0.075 0 0.5" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <light name="key" pos="0.1 -0.15 0.6" dir="0 0.25 -1" diffuse="0.5 0.5 0.5"
           castshadow="true"/>
    <geom name="floor" type="plane" size="0.4 0.4 0.01" pos="0 0 -0.035" material="floor"/>
    <geom name="base" type="cylinder" size="0.02 0.01" pos="0 0 -0.02" material="housing"/>
    <!-- The goal (both links stretched along +x) and link 1's stops at ±1.2 rad, drawn on
         the floor. -->
    <geom name="goal_mark" type="capsule" fromto="0 0 -0.03 0.2 0 -0.03" size="0.003"
          material="goal"/>
    <geom name="stop_plus" type="capsule" fromto="0 0 -0.03 0.0362358 0.0932039 -0.03"
          size="0.0015" material="stop"/>
    <geom name="stop_minus" type="capsule" fromto="0 0 -0.03 0.0362358 -0.0932039 -0.03"
          size="0.0015" material="stop"/>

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
            material="link1"/>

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
              material="link2"/>
        <geom name="elbow_hub" type="cylinder" size="0.011 0.009" material="housing"/>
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
