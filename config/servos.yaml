# Servo calibration: the one source for joint angle <-> pulse width (watschel_ik.config).
# Per joint: the integer pulse width (microseconds) measured at two joint angles (radians),
# linear in between. The mounting direction is in the sign of the slope: a mirrored servo
# simply has its pulses swapped. Pulses outside [pulse_min, pulse_max] are never sent
# (hard limits, also enforced by the firmware).
# `watschel-bridge calibrate` measures pulse_a/pulse_b at angle_a/angle_b, sets the limits to the
# joint ranges of watschel.yaml, stores the calibration in the chip's EEPROM and rewrites this file
# (comments kept); gen/ws_config.h (make -C firmware gen) is only the firmware's default.
# Ranges from the authors' workspace (../shared/FACTS.md): 1050-1650, 1450-2000, 1450-2000,
# 1050-1450 us over each joint's 45 degrees; recalibrate for your own servos.
frame_period: 0.020   # s, servo PWM frame (50 Hz); the firmware updates pulses once per frame
servos:
  right_hip_joint:        # delta11, range [-pi/4, 0]
    angle_a: 0.0
    pulse_a: 1650
    angle_b: -0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1650
  right_knee_joint:       # delta12, range [0, pi/4]
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
  left_hip_joint:         # delta21, range [-pi/4, 0], mounted mirrored
    angle_a: 0.0
    pulse_a: 1450
    angle_b: -0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
  left_knee_joint:        # delta22, range [0, pi/4], mounted mirrored
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1450
