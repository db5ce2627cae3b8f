<!--
  INFANTE flat-fish AUV (IST/ISR Lisbon), one free rigid body.

  Frames: world = NED (x north, y east, z down; gravity +z), body = FRD (x forward,
  y starboard, z down). Body origin = centre of gravity; inertia principal and aligned
  with the body axes. The hydrodynamic wrench is NOT computed by MuJoCo (density and
  viscosity are zero): auvsim installs a passive-force callback that reads the
  coefficients in <custom> below. Every number's source is in model/README.md.
-->
<mujoco model="infante">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 at 10 ms: the vehicle's fastest pole is ~1.2 rad/s and the fin servos 5 rad/s,
       so this is well resolved; RK4 keeps the 200 s reference error below 1e-4 m. -->
  <option timestep="0.01" integrator="RK4" gravity="0 0 9.81" density="0" viscosity="0"/>

  <size memory="1M"/>

  <custom>
    <!-- ============ Rigid body and restoring (assumed, model/README.md §2) ============ -->
    <numeric name="rho_kg_m3" data="1025"/>
    <!-- B / W: 1 = neutrally buoyant. -->
    <numeric name="buoyancy_to_weight" data="1.0"/>
    <!-- Centre of buoyancy in body FRD [m]; 5 cm above the centre of gravity. -->
    <numeric name="r_cb_m" data="0 0 -0.05"/>

    <!-- ============ Steering plane: paper eqs. 3, 5 (derived, README §1) ============
         Paper prints the model at u0 = 2 m/s; with F ∝ u, G ∝ u²:
         m - Y_vdot = 1/0.2532e-3, I_z - N_rdot = 1/0.2985e-3. -->
    <numeric name="m_minus_Y_vdot_kg" data="3949.447"/>
    <numeric name="Iz_minus_N_rdot_kg_m2" data="3350.084"/>
    <!-- C_Yv = -0.1790 (m - Y_vdot) / u0 -->
    <numeric name="C_Yv" data="-353.4755"/>
    <!-- C_Yr = -0.9091 (m - Y_vdot) / u0; includes the rigid-body -m (paper's f_s1) -->
    <numeric name="C_Yr" data="-1795.221"/>
    <!-- C_Yv|v| = -0.169 (m - Y_vdot), C_Yr|r| = 0.177 (m - Y_vdot) -->
    <numeric name="C_Yvv" data="-667.4566"/>
    <numeric name="C_Yrr" data="699.0521"/>
    <!-- C_Ydr = 0.1187 (m - Y_vdot) / u0² -->
    <numeric name="C_Ydr" data="117.1998"/>
    <!-- C_Nv = -0.4070 (I_z - N_rdot) / u0, C_Nr = -0.8526 (I_z - N_rdot) / u0 -->
    <numeric name="C_Nv" data="-681.7420"/>
    <numeric name="C_Nr" data="-1428.141"/>
    <!-- C_Nv|v| = 0.13 (I_z - N_rdot), C_Nr|r| = -0.0479 (I_z - N_rdot) -->
    <numeric name="C_Nvv" data="435.5109"/>
    <numeric name="C_Nrr" data="-160.4690"/>
    <!-- C_Ndr = -0.3178 (I_z - N_rdot) / u0² -->
    <numeric name="C_Ndr" data="-266.1642"/>

    <!-- ============ Surge: paper eq. 1 form (assumed values, README §3) ============ -->
    <numeric name="m_minus_X_udot_kg" data="2200"/>
    <numeric name="C_Xuu" data="-100"/>
    <numeric name="C_Xvv" data="-200"/>
    <numeric name="C_Xww" data="-200"/>
    <numeric name="C_Xrr" data="-100"/>
    <numeric name="C_Xqq" data="-100"/>
    <numeric name="C_Xdrdr" data="-30"/>
    <numeric name="C_Xdsds" data="-30"/>

    <!-- ============ Diving plane: same structure as steering (assumed, README §4) ============
         C_Zq includes the rigid-body +m, as C_Yr includes -m. -->
    <numeric name="m_minus_Z_wdot_kg" data="5000"/>
    <numeric name="Iy_minus_M_qdot_kg_m2" data="3500"/>
    <numeric name="C_Zw" data="-800"/>
    <numeric name="C_Zq" data="1200"/>
    <numeric name="C_Zww" data="-1500"/>
    <numeric name="C_Zqq" data="-300"/>
    <numeric name="C_Zds" data="117.1998"/>
    <numeric name="C_Mw" data="300"/>
    <numeric name="C_Mq" data="-1600"/>
    <numeric name="C_Mww" data="100"/>
    <numeric name="C_Mqq" data="-200"/>
    <numeric name="C_Mds" data="266.1642"/>

    <!-- ============ Roll (assumed, README §5) ============ -->
    <numeric name="Ix_minus_K_pdot_kg_m2" data="260"/>
    <numeric name="C_Kp" data="-150"/>
    <numeric name="C_Kpp" data="-100"/>

  </custom>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0" density="0"/>
      <default class="hull">
        <geom type="ellipsoid" rgba="0.95 0.72 0.10 1"/>
      </default>
      <default class="fin">
        <geom type="box" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="thruster">
        <geom type="cylinder" size="0.09 0.12" euler="0 1.5707963 0" rgba="0.35 0.35 0.40 1"/>
      </default>
    </default>
    <!-- Fin and thrust servos: MuJoCo first-order filter activation (act = actual fin angle
         or thrust), zero gain so MuJoCo applies no force itself; the hydrodynamics callback
         reads `act`. dynprm[0] is the servo time constant [s] (assumed, README §6). -->
    <default class="fin_servo">
      <general dyntype="filter" dynprm="0.2" gaintype="fixed" gainprm="0" biastype="none"
               ctrlrange="-0.7853982 0.7853982" actrange="-0.7853982 0.7853982"/>
    </default>
  </default>

  <worldbody>
    <body name="infante" pos="0 0 0">
      <freejoint name="root"/>
      <!-- Assumed: m = 2000 kg; inertia of a solid ellipsoid with semi-axes 2.25, 0.55, 0.30 m. -->
      <inertial pos="0 0 0" mass="2000" diaginertia="157.0 2061.0 2146.0"/>

      <!-- The hull shape the water sees (model/README.md §8): INFANTE's length and beam,
           the height that displaces the 2000 kg at rho_kg_m3 (4/3 pi a b c rho = m),
           centred on the centre of buoyancy r_cb_m. -->
      <geom name="hull" class="hull" pos="0 0 -0.05" size="2.25 0.55 0.37641967"/>
      <geom name="rudder_port" class="fin" pos="-2.05 -0.45 0" size="0.18 0.015 0.25"/>
      <geom name="rudder_starboard" class="fin" pos="-2.05 0.45 0" size="0.18 0.015 0.25"/>
      <geom name="stern_plane_port" class="fin" pos="-2.05 -0.65 0" size="0.18 0.20 0.015"/>
      <geom name="stern_plane_starboard" class="fin" pos="-2.05 0.65 0" size="0.18 0.20 0.015"/>
      <geom name="thruster_port" class="thruster" pos="-2.20 -0.30 0"/>
      <geom name="thruster_starboard" class="thruster" pos="-2.20 0.30 0"/>

      <site name="imu" pos="0 0 0"/>
      <site name="pressure" pos="0 0 0"/>
      <site name="rudder" pos="-2.05 0 0"/>
      <site name="stern_plane" pos="-2.05 0 0"/>
      <site name="thrust" pos="-2.20 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Rudder ±45° (paper §5.1); positive rudder -> positive sway force, negative yaw moment. -->
    <general name="rudder" class="fin_servo" site="rudder"/>
    <!-- Stern plane ±45°; positive -> positive (downward) heave force at the stern, nose up. -->
    <general name="stern_plane" class="fin_servo" site="stern_plane"/>
    <!-- Thrust [N] along body +x, first-order lag. -->
    <general name="thrust" dyntype="filter" dynprm="1.0" gaintype="fixed" gainprm="0"
             biastype="none" site="thrust" ctrlrange="-500 1500" actrange="-500 1500"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
    <framepos name="pressure_position" objtype="site" objname="pressure"/>
    <velocimeter name="velocimeter" site="imu"/>
  </sensor>
</mujoco>
