# Kajita's textbook example (Introduction to Humanoid Robotics, walking pattern generation with
# modified foot placement, Fig. 4.25 algorithm): a human-sized biped in SI units.
# A ROS 2 parameter file: `lip_node --ros-args --params-file config/lip_kajita.yaml`.
# The CoM starts at rest over the initial support foot p^(0) = (0, 0) (REP 103, y left).
/**:
  ros__parameters:
    t_sup: 0.8                  # s, support time
    z_c: 0.8                    # m, CoM height
    g: 9.81                     # m/s^2
    a: 10.0                     # weight of the position error
    b: 1.0                      # weight of the velocity error
    step_x: [0.0, 0.3, 0.3, 0.3, 0.0]   # m, s_x^(1..5)
    step_y: [0.2, 0.2, 0.2, 0.2, 0.2]   # m, s_y^(1..5)
    com: [0.0, 0.0]             # m
    com_velocity: [0.0, 0.0]    # m/s
    foot: [0.0, 0.0]            # m, p^(0) = p*^(0)
    stop_at_end: true           # the textbook: the last primitive brings the CoM to rest (s^(N+1) = 0)
    frame_id: "lip"
    mapping:
      hip_z: 0.08               # m, Watschel's hip height for z_c
      keyframes_per_phase: 2
      time_scale: 0.0           # 0 = dynamic similarity sqrt(hip_z/z_c)
      x_scale: 0.0              # 0 = hip_z/z_c
# Not reachable by Watschel: at t = 0 the CoM rests over the support foot, which would need
# a lean no joint configuration gives (lip_node logs which keyframe; docs/lip.md).
