# 3D-LIP walking pattern of the Watschel paper (section II-C), for lip_node and watschel-lip.
# A ROS 2 parameter file: `lip_node --ros-args --params-file config/lip_paper.yaml`.
# Units: the paper's "units" (CoM height 1 unit); with g = 9.81 units/s^2 the times are seconds.
# Frame: REP 103 (x forward, y LEFT). The paper calls its foot at y = -0.625 "left" and the
# one at +0.625 "right", so its y axis points right; every y below is mirrored to REP 103.
# The initial CoM velocity 1.33 points (paper frame) at the paper's "right" foot, the support
# foot after the left one is lifted: in REP 103 the support is the right foot at y = -0.625
# and the CoM moves at -1.33 towards it.
#
# T_sup: the paper does not state it. 0.5287408 s is the support time at which the paper's
# initial y velocity is exactly the symmetric walk primitive's start velocity for s_y = 1.25:
# v̄y = (C-1)/(T_c S) * s_y/2 = tanh(T_sup/(2 T_c)) * s_y/(2 T_c) = 1.33
# <=> T_sup = 2 T_c artanh(1.33 T_c / 0.625), T_c = sqrt(z_c/g) = 0.3193 s.
# docs/lip.md compares the resulting placements with the paper's table step by step.
/**:
  ros__parameters:
    t_sup: 0.5287408319147807   # s, support time (see above)
    z_c: 1.0                    # unit, CoM height
    g: 9.81                     # unit/s^2
    a: 1.0                      # weight of the position error (paper: trial and error)
    b: 1.0                      # weight of the velocity error
    step_x: [0.0, 0.25, 0.25, 0.25, 0.0]     # s_x^(1..5), unit
    step_y: [1.25, 1.25, 1.25, 1.25, 1.25]   # s_y^(1..5), unit
    com: [0.0, 0.0]             # initial CoM (x, y), unit
    com_velocity: [0.04, -1.33] # initial CoM velocity, unit/s (paper: 0.04, 1.33 with y right)
    foot: [0.0, -0.625]         # p^(0) = p*^(0): initial support (right) foot, unit
    # true: the last primitive stops the walk (s^(N+1) = 0, Kajita's Fig. 4.25); false: the walk
    # goes on with the last step repeated (s^(N+1) = s^(N)), which gives the paper's s_y*^(5) = 1.25
    # (`watschel-lip config/lip_paper.yaml --no-stop-at-end`; docs/lip.md compares both).
    stop_at_end: true
    frame_id: "lip"             # frame of the published footsteps and CoM path
    # Mapping to Watschel (watschel_lip.mapping, docs/lip.md): hip_z = z_c * length scale.
    mapping:
      hip_z: 0.08               # m, Watschel's hip height for z_c (the gait's 7.8-8.3 cm)
      keyframes_per_phase: 2    # keyframes per support phase (switch and mid-stance)
      time_scale: 0.0           # robot s per plan s; 0 = dynamic similarity sqrt(hip_z/z_c)
      # m per plan unit along x; 0 = hip_z/z_c (0.08) which asks more than Watschel's feet reach
      # (about +-1.3 cm from the hip end at 8 cm height): 0.05 makes a 0.25 unit step 1.25 cm.
      x_scale: 0.05
    # The paper's table of modified steps (section II-C), printed beside ours for comparison.
    reported:
      step_x_modified: [0.0, 0.242, 0.265, 0.25, -0.02]
      step_y_modified: [1.25, 1.27, 1.26, 1.25, 1.25]
