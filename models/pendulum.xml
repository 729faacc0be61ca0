<!--
  DC-motor inverted pendulum of the thesis, Table 4-1 and equation 4-11:

      J θ'' = M g l sin θ − (b + K²/R) θ' + (K/R) u

  θ = 0 is upright (the pole's centre of mass straight above the hinge), θ = π hangs down.
  The control input u is the motor terminal voltage in volts.

  How each term of 4-11 is produced:
    * gravity torque M g l sin θ: a body of mass M whose centre of mass sits at +z·l above a
      hinge about +y (a positive rotation about +y tips +z towards +x, where gravity pulls
      it further: +M g l sin θ);
    * total inertia J about the hinge: the pole's own inertia about its centre of mass is set
      to J − M l² = 1.91e-4 − 0.055·0.042² = 9.398e-5 kg m², so that MuJoCo's
      I_com + M l² is exactly J;
    * viscous damping b: joint damping;
    * motor torque (K/R) u − (K²/R) θ': MuJoCo's dcmotor actuator with terminal resistance
      R and motor constant K, no inductance (the current is algebraic, i = (u − K θ')/R).

  Integration: RK4 with a 5 ms step (6 physics steps per 0.03 s control period). This is the
  cheapest step that keeps the trajectory within 1e-4 rad of an accurate integration of 4-11
  over a 3 s trial under swinging voltages that pass near upright (tests/test_pendulum_model.py;
  the first-order integrators are ~1e-2 rad off at 1 ms and up to O(1) rad near upright).
-->
<mujoco model="dc_motor_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <!-- g = 9.81 m/s² (Table 4-1); timestep 5e-3 s; RK4 integrator. -->
  <option timestep="0.005" integrator="RK4" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <worldbody>
    <light pos="0 -0.5 0.5" dir="0 1 -1"/>
    <!-- Motor housing, visual only (no mass: geoms of the world body are static). -->
    <geom name="motor_housing" type="cylinder" size="0.02 0.015" pos="0 0.02 0"
          euler="1.5707963267948966 0 0" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <body name="pole" pos="0 0 0">
      <!-- Hinge about +y through the motor shaft; qpos = θ (rad), qvel = θ' (rad/s).
           b = 3.0e-6 N m s viscous damping (Table 4-1, "damping z"). The model has no Coulomb
           friction; the mismatch variants add some, and the stiff friction impedance below
           (time constant 2·timestep) keeps it from creeping under sub-threshold torques. -->
      <joint name="hinge" type="hinge" axis="0 1 0" damping="3.0e-6"
             solreffriction="0.01 1" solimpfriction="0.9999 0.9999 0.001"/>
      <!-- M = 5.50e-2 kg (pendulum mass); centre of mass at l = 4.20e-2 m above the hinge
           (pendulum length); I_com = J − M l² = 9.398e-5 kg m² about y, with J = 1.91e-4 kg m²
           (pendulum inertia). The x and z entries only need to satisfy the triangle inequality. -->
      <inertial pos="0 0 0.042" mass="0.055" diaginertia="9.398e-5 9.398e-5 1e-9"/>
      <!-- Visual geometry: a disc with an off-centre mass, as on the setup (no mass of its own). -->
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.042" size="0.004"
            rgba="0.8 0.6 0.2 1" mass="0" contype="0" conaffinity="0"/>
      <geom name="bob" type="sphere" pos="0 0 0.042" size="0.01" rgba="0.8 0.2 0.2 1"
            mass="0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- DC motor: R = 9.50 Ω rotor (terminal) resistance, K = 5.36e-2 N m/A torque constant
         (= back-EMF constant, V s/rad). Torque (K/R) u − (K²/R) θ' = 5.642105e-3 u − 3.024168e-4 θ' N m.
         u ∈ [−3, 3] V (Table 4-1, a_min/a_max); the simulator clamps, the task also clips. -->
    <dcmotor name="motor" joint="hinge" resistance="9.5" motorconst="0.0536 0.0536"
             ctrlrange="-3 3"/>
  </actuator>
</mujoco>
