# servo_bridge_node parameters (any node name or namespace).
/**:
  ros__parameters:
    port: /dev/ttyUSB0       # serial port of the Nano/Uno
    baud: 115200
    timeout: 0.5             # s, per request
    retries: 3
    repeat: 1                # playbacks per sequence, 0 = forever
    autoplay: true           # play as soon as the upload is committed
    diagnostics_period: 1.0  # s
    reconnect_min: 0.2       # s, first reconnect delay; doubles up to reconnect_max
    reconnect_max: 5.0       # s
    on_reset: report         # after a chip reset: report | upload (the last sequence again) | resume (and play it)
