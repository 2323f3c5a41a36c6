# Parameters of twin_node (ros2 run watschel_sim twin_node --ros-args --params-file ...; twin.launch.py).
# The physics itself (timestep, servo model, fall limits) is in watschel_sim/config/twin.yaml.
/**:
  ros__parameters:
    foot: ""               # foot design of config/feet.yaml; "" = its default
    servo_speed: 0.0       # deg/s of the servo model; 0 = the twin's servo (nominal or identified); start only
    rate: 1.0              # sim seconds per wall second; 1.0 = real time, (0, 100]
    publish_rate: 100.0    # Hz, joint_states, gcom, base_pose and /clock; (0, 1000]
    frame_id: world        # frame of gcom and base_pose
    viewer: false          # open MuJoCo's passive viewer (only where a display exists)
    report_dir: ""         # folder for the walk report of each sequence (gcom.csv, summary.json, figures); "" = none
    report_gait: ""        # gait file (or name in config/gaits/) the sequences come from; "" = metrics only, no LIP
    report_profile: real   # timing profile of report_gait the sequences were made with
    settle: 0.5            # s recorded after a sequence ends before its report is written, [0, 60]
    report_max_s: 120.0    # s recorded at most per sequence (the memory bound, about 0.4 MB a second), (0, 600]
    video: true            # also write walk.mp4 (needs an offscreen MUJOCO_GL: egl or osmesa)
    record: ""             # folder for a rosbag2 MCAP bag per run (twin_node_<UTC time>/): keyframe_sequence,
                           # task_keyframe_sequence, joint_states, gcom, base_pose, /diagnostics; "" = off; start only
