# Parameters of keyframe_publisher (ros2 run watschel_keyframes keyframe_publisher --ros-args --params-file ...;
# twin.launch.py and robot.launch.py, whose gait/profile arguments override the first two).
/**:
  ros__parameters:
    gait: waddle       # name in config/gaits/ or a path to a gait file (watschel_keyframes.gait.DEFAULT_GAIT)
    profile: real      # timing profile in the gait file (real | speed_400 | ...)
    cycles: -1         # repetitions of the gait's cycle; -1 = the gait file's count
    method: grid       # IK: grid (the paper's search on the servo pulse grid) | grid-exhaustive | lattice | analytic
