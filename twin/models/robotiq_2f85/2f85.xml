<!-- Robotiq 2F-85 parallel gripper, glassgrasp's simplified model: default classes, the closing
     tendon, the finger coupling and the actuator.

     An include fragment: the scene (twin::model::mjcf) includes this file at its top level; the
     gripper's body `gripper` is on the UR3e's flange (../ur3e/ur3e_body.xml) or free
     (2f85_free.xml), and holds 2f85_links.xml. The scene's <compiler angle="radian"
     autolimits="true"/> and its main default class (contact solref 0.004 1, solimp
     0.95 0.99 0.001) apply.

     Frame (graspnetAPI's, twin/src/gripper.rs): origin at the centre of the mounting face on the
     flange, x = approach, y = closing axis (left finger at −y, right at +y), z = x × y.

     Linkage: the real 2F-85 closes through a four-bar linkage per side driven by one motor. Here
     two prismatic fingers (slide joints along ±y, 0 open to 0.0425 m closed each, half the
     85 mm stroke) are coupled by a joint equality (right = left, so they stay symmetric about
     the gripper axis as the parallel linkage does), and one force-limited position actuator
     drives the fixed tendon closure = q_left + q_right (the total closing travel, m; ctrl 0 is
     fully open, 0.085 closed). The tendon acts on each finger with coefficient 1, so the
     actuator's force limit is the force each pad presses with: the grip force. The tips' small
     motion along the approach while closing is not modelled.

     Sources of the figures:
     - Stroke 85 mm, grip force 20-235 N, closing speed 20-150 mm/s, mass 0.925 kg: Robotiq
       2F-85/2F-140 instruction manual, §6 specifications. The grip force limit is 25 N per pad,
       a low setting, as for glass; the closing speed (0.15 m/s, the maximum) is the trial's
       (twin::gripper::CLOSING_SPEED), not the model's.
     - Pad friction 0.8 (sliding; torsional 0.005, rolling 0.0001): dry rubber on glass, typical
       tables give 0.6-1.0 (Engineering ToolBox, "Friction and friction coefficients"); the lower
       middle is taken so that grasps are not flattered. condim 4: sliding and torsional
       friction at the pads' contacts.
     - Actuator kp 2000 N/m with dampratio 1 (critically damped), finger joints' damping 2 N·s/m
       and armature 0.01 kg: model choices, not published figures. -->
<mujocoinclude>
  <default>
    <!-- Robot geoms: contype 2, conaffinity 0, so they never collide with each other; the desk
         and objects (contype 1, conaffinity 3) collide with them. -->
    <default class="2f85">
      <geom contype="2" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" friction="0.5 0.005 0.0001"/>
      <default class="pad">
        <geom condim="4" friction="0.8 0.005 0.0001" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="finger">
        <joint type="slide" damping="2" armature="0.01"/>
      </default>
    </default>
  </default>

  <tendon>
    <fixed name="closure">
      <joint joint="left_finger" coef="1"/>
      <joint joint="right_finger" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <!-- right_finger = left_finger (polycoef: q_right = 0 + 1·q_left), as stiff as a contact. -->
    <joint joint1="right_finger" joint2="left_finger" polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>

  <actuator>
    <position name="gripper" tendon="closure" kp="2000" dampratio="1" ctrlrange="0 0.085" forcerange="-25 25"/>
  </actuator>
</mujocoinclude>
