# Parameters of servo_bridge_node (ros2 run watschel_servo_bridge servo_bridge_node --ros-args --params-file ...;
# robot.launch.py, whose `port` argument overrides the port below). Any node name or namespace.
/**:
  ros__parameters:
    port: /dev/ttyUSB0       # serial port of the Nano/Uno
    baud: 115200             # baud rate of the firmware's UART, bit/s
    timeout: 0.5             # s, per request
    retries: 3               # resends per request before the link counts as lost
    repeat: 1                # playbacks per sequence, 0 = forever (<= 65535)
    autoplay: true           # play as soon as the upload is committed
    diagnostics_period: 1.0  # s, between diagnostics messages
    reconnect_min: 0.2       # s, first reconnect delay; doubles up to reconnect_max
    reconnect_max: 5.0       # s, longest reconnect delay
    reset_wait: 2.0          # s of silence after opening the port: a Nano resets (DTR) and its bootloader listens first; 0..10, 0 if the port does not reset the board
    on_reset: report         # after a chip reset: report | upload (the last sequence again) | resume (and play it)
    record: ""               # folder for a rosbag2 MCAP bag of each run (keyframe_sequence, /diagnostics with the firmware STATUS); "" = off
