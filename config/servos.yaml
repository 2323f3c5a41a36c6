# Servo calibration: the one source for joint angle <-> pulse width (watschel_ik.config).
# Per joint: the integer pulse width (microseconds) measured at two joint angles (radians),
# linear in between. The mounting direction is in the sign of the slope: a mirrored servo
# simply has its pulses swapped. Pulses outside [pulse_min, pulse_max] are never sent
# (hard limits, also enforced by the firmware).
# `watschel-bridge calibrate` measures pulse_a/pulse_b at angle_a/angle_b, sets the limits to the
# joint ranges of watschel.yaml, stores the calibration in the chip's EEPROM and rewrites this file
# (comments kept); gen/ws_config.h (make -C firmware gen) is only the firmware's default.
# Calibrations from the authors' workspace (../shared/FACTS.md, their message channels ch0..ch3);
# recalibrate for your own servos. Which leg is which (docs/sequence.md, "The authors' poses"):
# the authors' d[1] leg is the one of paper eq. 6, drawn "Right Leg" in their GUI, so it is the
# right leg here (FACTS rates this about 70 % sure: some of their labels disagree); d[0] is the left.
#   right_hip_joint  = their ch1 (upper joint of d[1]),  right_knee_joint = their ch3 (lower joint of d[1])
#   left_hip_joint   = their ch0 (upper joint of d[0]),  left_knee_joint  = their ch2 (lower joint of d[0])
# If your robot's "right" servos turn out to be their d[0] pair, swap the two legs' blocks below.
frame_period: 0.020   # s, servo PWM frame (50 Hz); the firmware updates pulses once per frame
servos:
  right_hip_joint:        # delta11, range [-pi/4, 0]; authors' ch1: 0 deg -> 1450, -45 deg -> 2000
    angle_a: 0.0
    pulse_a: 1450
    angle_b: -0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
  right_knee_joint:       # delta12, range [0, pi/4]; authors' ch3: 0 deg -> 1450, 45 deg -> 1050
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1450
  left_hip_joint:         # delta21, range [-pi/4, 0]; authors' ch0: 0 deg -> 1650, -45 deg -> 1050
    angle_a: 0.0
    pulse_a: 1650
    angle_b: -0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1650
  left_knee_joint:        # delta22, range [0, pi/4]; authors' ch2: 0 deg -> 1450, 45 deg -> 2000
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
