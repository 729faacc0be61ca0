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

  <!-- Everything from here to the pole body is visual only: cameras, lights, materials and
       geoms that collide with nothing and have no mass (the world body's geoms are static).
       Compiled with them discarded (MjSpec.discard_visual) the model steps bit for bit the
       same (tests/test_models_visual.py). -->
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="1024"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.72 0.74 0.78" rgb2="0.62 0.64 0.69"
             mark="edge" markrgb="0.55 0.57 0.62" width="512" height="512"/>
    <material name="backdrop" texture="grid" texrepeat="12 12" specular="0"/>
    <material name="housing" rgba="0.22 0.23 0.26 1" specular="0.5" shininess="0.5"/>
    <material name="rod" rgba="0.85 0.62 0.2 1" specular="0.6" shininess="0.7"/>
    <material name="bob" rgba="0.78 0.13 0.12 1" specular="0.6" shininess="0.8"/>
    <material name="upright" rgba="0.15 0.6 0.3 0.45"/>
  </asset>

  <worldbody>
    <!-- "front": looking along the hinge axis (+y), x to the right, upright (θ = 0) up;
         positive θ swings the bob to the right. -->
    <camera name="front" pos="0 -0.25 0.005" xyaxes="1 0 0 0 0 1" fovy="35"/>
    <light name="key" pos="0.12 -0.3 0.25" dir="-0.35 1 -0.8" diffuse="0.5 0.5 0.5"
           castshadow="true"/>
    <light name="fill" pos="-0.2 -0.3 0.05" dir="0.6 1 0" diffuse="0.25 0.25 0.25"
           castshadow="false"/>
    <geom name="backdrop" type="plane" size="0.2 0.2 0.01" pos="0 0.045 0"
          euler="1.5707963267948966 0 0" material="backdrop" contype="0" conaffinity="0"/>
    <!-- Motor housing. -->
    <geom name="motor_housing" type="cylinder" size="0.02 0.015" pos="0 0.02 0"
          euler="1.5707963267948966 0 0" material="housing" contype="0" conaffinity="0"/>
    <!-- The goal: a faint line from the hinge straight up, behind the pole. -->
    <geom name="upright_mark" type="capsule" fromto="0 0.0045 0 0 0.0045 0.062" size="0.0012"
          material="upright" contype="0" conaffinity="0"/>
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
            material="rod" mass="0" contype="0" conaffinity="0"/>
      <geom name="bob" type="sphere" pos="0 0 0.042" size="0.01" material="bob"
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
