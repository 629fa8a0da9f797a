<!-- Universal Robots UR3e, glassgrasp's simplified model: the body tree, base to flange, with the
     Robotiq 2F-85 on the flange. Classes and actuators are in ur3e.xml (read its notes first).

     An include fragment: the scene includes it inside a <frame> at the arm's placement
     (twin::ArmPlacement, world_from_base: on the desk top, rotated about z). The base frame is
     DH frame 0: origin on joint 1's axis at the mounting face, z up along joint 1. Include paths
     in MuJoCo are relative to the scene file, not to this file.

     How the bodies are written (twin/src/ur3e.rs has the DH chain these numbers come from):
     - Body link_i's frame is DH frame i−1 followed by joint i's rotation at its home angle,
       Rz(home_i) (the fixed part of joint i−1's DH transform, Tz(d) Tx(a) Rx(α), then Rz(home_i));
       joint i turns about the body's z with ref = home_i, so qpos0 is the home pose and the
       kinematics are the DH chain's. Positions and quaternions are written to 6 decimals.
     - Inertial: the link's mass and centre of mass from the UR DH table (the COM given in DH
       frame i, here in the body frame); inertia of a solid cylinder of that mass with the link's
       capsule radius, as long as the link's DH segment (at least 0.08 m), about its centre, along
       the segment (6 decimals).
     - Collision: one capsule per link along its DH segment (joint i's origin to DH frame i's
       origin; the first one starts above the base casing). Radii: UR3e joint housings ≈ Ø 90 mm
       at the base and shoulder (0.045), Ø 75 mm at the elbow (0.038), Ø 63 mm at the wrists
       (0.032), from the UR3e dimension drawing, rounded.
     - The base casing (Ø 128 mm, UR3e base drawing) stands on the desk; the base is fixed, so it
       never makes contacts with the desk. -->
<mujocoinclude>
  <body name="ur3e_base" childclass="ur3e">
    <geom name="base_casing" type="cylinder" size="0.064 0.04" pos="0 0 0.04"/>
    <!-- Joint 1 (base): home 0. -->
    <body name="link_1" pos="0 0 0" quat="1 0 0 0" gravcomp="1">
      <joint name="shoulder_pan" class="ur3e_large" ref="0" range="-6.283185 6.283185"/>
      <inertial pos="0 0 0.13185" mass="1.98" fullinertia="0.004807 0.004807 0.002005 0 0 0"/>
      <geom name="link_1_capsule" type="capsule" fromto="0 0 0.09 0 0 0.15185" size="0.045"/>
      <!-- Joint 2 (shoulder): DH frame 1 = Tz(d1) Rx(π/2), home −1.9. -->
      <body name="link_2" pos="0 0 0.15185" quat="-0.411312 -0.411312 -0.575172 0.575172" gravcomp="1">
        <joint name="shoulder_lift" class="ur3e_large" ref="-1.9" range="-6.283185 6.283185"/>
        <inertial pos="-0.11355 0 0.1157" mass="3.4445" fullinertia="0.003488 0.01877 0.01877 0 0 0"/>
        <geom name="link_2_capsule" type="capsule" fromto="0 0 0 -0.24355 0 0" size="0.045"/>
        <!-- Joint 3 (elbow): DH frame 2 = Tx(a2), home 1.5. -->
        <body name="link_3" pos="-0.24355 0 0" quat="0.731689 0 0 0.681639" gravcomp="1">
          <joint name="elbow" class="ur3e_large" ref="1.5" range="-3.141593 3.141593"/>
          <inertial pos="-0.1632 0 0.0238" mass="1.437" fullinertia="0.001038 0.005962 0.005962 0 0 0"/>
          <geom name="link_3_capsule" type="capsule" fromto="0 0 0 -0.2132 0 0" size="0.038"/>
          <!-- Joint 4 (wrist 1): DH frame 3 = Tx(a3), home −π/2 + 0.4. -->
          <body name="link_4" pos="-0.2132 0 0" quat="0.833492 0 0 -0.552531" gravcomp="1">
            <joint name="wrist_1" class="ur3e_wrist" ref="-1.170796" range="-6.283185 6.283185"/>
            <inertial pos="0 -0.01 0.13105" mass="0.871" fullinertia="0.00147 0.00147 0.000446 0 0 0"/>
            <geom name="link_4_capsule" type="capsule" fromto="0 0 0 0 0 0.13105" size="0.032"/>
            <!-- Joint 5 (wrist 2): DH frame 4 = Tz(d4) Rx(π/2), home −π/2. -->
            <body name="link_5" pos="0 0 0.13105" quat="0.5 0.5 0.5 -0.5" gravcomp="1">
              <joint name="wrist_2" class="ur3e_wrist" ref="-1.570796" range="-6.283185 6.283185"/>
              <inertial pos="0 0.01 0.08535" mass="0.805" fullinertia="0.000695 0.000695 0.000412 0 0 0"/>
              <geom name="link_5_capsule" type="capsule" fromto="0 0 0 0 0 0.08535" size="0.032"/>
              <!-- Joint 6 (wrist 3): DH frame 5 = Tz(d5) Rx(−π/2), home 0. -->
              <body name="link_6" pos="0 0 0.08535" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint name="wrist_3" class="ur3e_wrist" ref="0" range="-6.283185 6.283185"/>
                <inertial pos="0 0 0.0721" mass="0.261" fullinertia="0.000251 0.000251 0.000134 0 0 0"/>
                <geom name="link_6_capsule" type="capsule" fromto="0 0 0 0 0 0.0921" size="0.032"/>
                <!-- The flange is DH frame 6 = Tz(d6). The 2F-85 sits on it with its approach
                     (gripper x) along the flange's z and its closing axis (gripper y) along the
                     flange's y (twin::gripper::FLANGE_FROM_GRIPPER): a rotation of −π/2 about y. -->
                <frame pos="0 0 0.0921" quat="-0.707107 0 0.707107 0">
                  <body name="gripper" childclass="2f85" gravcomp="1">
                    <include file="models/robotiq_2f85/2f85_links.xml"/>
                  </body>
                </frame>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</mujocoinclude>
