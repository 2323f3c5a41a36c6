# Parameters of ik_node (ros2 run watschel_ik ik_node --ros-args --params-file ...; twin.launch.py source:=lip).
/**:
  ros__parameters:
    method: grid           # IK: grid (the paper's search on the servo pulse grid, eqs. 6-11) | grid-exhaustive | lattice | analytic
