<!-- Universal Robots UR3e, glassgrasp's simplified model: default classes and actuators.

     An include fragment: the scene (twin::model::mjcf) includes this file at its top level and
     ur3e_body.xml inside the frame that places the arm's base; the 2F-85 on the flange comes
     from ../robotiq_2f85/. The scene's <compiler angle="radian" autolimits="true"/> applies (all
     angles in rad, limits implied by ranges), and its main default class gives every contact
     solref 0.004 1 (2 × timestep, critically damped) and solimp 0.95 0.99 0.001.

     Sources of the figures (see also twin/src/ur3e.rs, which keeps the DH chain, joint limits,
     speed limits, the home pose and the IK, and whose tests compare them with this model):
     - DH parameters (d1 0.15185, a2 −0.24355, a3 −0.2132, d4 0.13105, d5 0.08535, d6 0.0921 m),
       link masses and centres of mass: Universal Robots, "DH parameters for calculations of
       kinematics and dynamics" (UR support article, UR3e table).
     - Joint ranges: UR3e technical specifications, ±360° on all joints; the elbow is held to
       ±180°, which is what the arm's geometry allows without folding into itself. Written as
       ±6.283185 / ±3.141593 rad.
     - Torque limits (the actuators' forcerange): joint sizes, base and shoulder 54 N·m, elbow
       28 N·m, wrists 12 N·m (UR "max joint torques" support article).
     - Armature (reflected rotor inertia), kg·m²: not published; estimated as rotor inertia ×
       gear ratio² for harmonic drives of ratio ≈ 100 (base, shoulder, elbow: 5e-6 kg·m² rotor →
       0.05; wrists: 2e-6 → 0.02), which also keeps the stiff position loops well-conditioned.
     - Joint damping 0.5 N·m·s/rad: a model choice, not a published figure.
     - Gravity compensation: every link has gravcomp 1 and every joint actuatorgravcomp, so
       gravity is compensated and the compensation is counted as actuator force (qfrc_actuator),
       as the real arm's controller supplies it.

     Actuators: position servos on the offset from home, MuJoCo's general actuator with
     gain kp and affine bias (kp·home, −kp, 1): force = kp·ctrl + kp·home − kp·q − kv·q̇, so
     ctrl = joint target − home (rad) and ctrl 0 holds the home pose (twin::ur3e::HOME, also the
     joints' ref, so qpos0 is home). A positive third bias parameter of a servo (gain = −bias₁)
     is MuJoCo's dampratio: 1 = critical damping at the reference configuration, so steps do not
     overshoot. kp (N·m/rad) 2500, 2500, 1500, 500, 500, 300: high enough that the arm follows its
     trajectory within a few mrad, low enough that kp·dt²/I stays far inside the stability limit.
     ctrlrange is the joint range minus home; biasprm[0] = kp·home. -->
<mujocoinclude>
  <default>
    <!-- Robot geoms: contype 2, conaffinity 0, so they never collide with each other; the desk
         and objects (contype 1, conaffinity 3) collide with them. -->
    <default class="ur3e">
      <geom contype="2" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" friction="0.5 0.005 0.0001"/>
      <joint axis="0 0 1" damping="0.5" actuatorgravcomp="true"/>
      <general biastype="affine"/>
      <!-- Base, shoulder, elbow (harmonic drive size 1). -->
      <default class="ur3e_large">
        <joint armature="0.05"/>
      </default>
      <!-- Wrists 1-3. -->
      <default class="ur3e_wrist">
        <joint armature="0.02"/>
      </default>
    </default>
  </default>

  <actuator>
    <general class="ur3e" name="shoulder_pan" joint="shoulder_pan" gainprm="2500" biasprm="0 -2500 1" ctrlrange="-6.283185 6.283185" forcerange="-54 54"/>
    <general class="ur3e" name="shoulder_lift" joint="shoulder_lift" gainprm="2500" biasprm="-4750 -2500 1" ctrlrange="-4.383185 8.183185" forcerange="-54 54"/>
    <general class="ur3e" name="elbow" joint="elbow" gainprm="1500" biasprm="2250 -1500 1" ctrlrange="-4.641593 1.641593" forcerange="-28 28"/>
    <general class="ur3e" name="wrist_1" joint="wrist_1" gainprm="500" biasprm="-585.398163 -500 1" ctrlrange="-5.112389 7.453982" forcerange="-12 12"/>
    <general class="ur3e" name="wrist_2" joint="wrist_2" gainprm="500" biasprm="-785.398163 -500 1" ctrlrange="-4.712389 7.853982" forcerange="-12 12"/>
    <general class="ur3e" name="wrist_3" joint="wrist_3" gainprm="300" biasprm="0 -300 1" ctrlrange="-6.283185 6.283185" forcerange="-12 12"/>
  </actuator>
</mujocoinclude>
