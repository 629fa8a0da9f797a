<!-- Robotiq 2F-85, glassgrasp's simplified model: what the gripper's body `gripper` holds (its
     inertial, base, palm, the two fingers and the tool centre point). Classes, tendon, equality
     and actuator are in 2f85.xml (read its notes first).

     An include fragment for the inside of body `gripper` (childclass 2f85), which
     ../ur3e/ur3e_body.xml mounts on the flange and 2f85_free.xml makes free. Gripper frame, m.

     The geometry is the grasp stage's (pipeline/src/grasp/robotiq.rs: the executability check
     sweeps this same gripper), and the twin's tests compare the compiled model with it:
     - base (housing + coupling): cylinder along x from 0 to 0.075, radius 0.0375 (Ø 75 mm,
       the manual's dimension drawing);
     - palm (knuckle housing): box with half extents 0.015 0.03 0.02, its front face at x = 0.105;
     - finger links: from the palm's front face (0.105) to the fingertips (0.163), 8 mm thick
       behind the pad, 22 mm wide;
     - pads: 37.5 mm along x ending at the fingertips, 4 mm thick, 22 mm wide (Menagerie's
       pad_box1/2 size).
     Each finger body's origin is its pad's inner face at the open position, y = ∓0.0425 (half
     the stroke); the slide joint closes it along ±y by up to 0.0425.

     Masses: 0.925 kg in all (the manual); 0.08 kg per finger (linkage and pad, estimated), the
     remaining 0.765 kg in the base. Inertias: solid cylinders along x, the base's of radius
     0.0375 and length 0.105 centred at x = 0.0525, each finger's of radius 0.01 and length
     0.058 at the finger link's centre (6 decimals).

     tcp: the pads' centre between the fingers (x = 0.163 − 0.0375/2 = 0.14425). -->
<mujocoinclude>
  <inertial pos="0.0525 0 0" mass="0.765" fullinertia="0.000538 0.000972 0.000972 0 0 0"/>
  <geom name="gripper_base" type="cylinder" fromto="0 0 0 0.075 0 0" size="0.0375"/>
  <geom name="gripper_palm" type="box" pos="0.09 0 0" size="0.015 0.03 0.02"/>
  <body name="left_finger_link" pos="0 -0.0425 0" gravcomp="1">
    <joint name="left_finger" class="finger" axis="0 1 0" range="0 0.0425"/>
    <inertial pos="0.134 -0.008 0" mass="0.08" fullinertia="0.000004 0.000024 0.000024 0 0 0"/>
    <geom name="left_finger_body" type="box" pos="0.134 -0.008 0" size="0.029 0.004 0.011"/>
    <geom name="left_pad" class="pad" type="box" pos="0.14425 -0.002 0" size="0.01875 0.002 0.011"/>
  </body>
  <body name="right_finger_link" pos="0 0.0425 0" gravcomp="1">
    <joint name="right_finger" class="finger" axis="0 -1 0" range="0 0.0425"/>
    <inertial pos="0.134 0.008 0" mass="0.08" fullinertia="0.000004 0.000024 0.000024 0 0 0"/>
    <geom name="right_finger_body" type="box" pos="0.134 0.008 0" size="0.029 0.004 0.011"/>
    <geom name="right_pad" class="pad" type="box" pos="0.14425 0.002 0" size="0.01875 0.002 0.011"/>
  </body>
  <site name="tcp" pos="0.14425 0 0" size="0.004"/>
</mujocoinclude>
