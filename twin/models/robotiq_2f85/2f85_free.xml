<!-- Robotiq 2F-85 as a free body (the twin's floating mode): body `gripper` with a free joint of
     the same name, holding 2f85_links.xml. The scene includes it inside a <frame> at the parked
     pose and welds it to its mocap body `gripper_target`, which the trial moves: the weld gives
     the gripper real velocities, so its pads drag objects by friction (a body rigidly parented
     to a mocap body only teleports). Classes, tendon, equality and actuator: 2f85.xml. -->
<mujocoinclude>
  <body name="gripper" childclass="2f85" gravcomp="1">
    <freejoint name="gripper"/>
    <include file="models/robotiq_2f85/2f85_links.xml"/>
  </body>
</mujocoinclude>
