# Watschel robot geometry: the one source every package reads (watschel_ik.config).
# SI units only: metres, radians, kilograms. Values from the paper and ../shared/FACTS.md.
# Index convention (paper, Fig. 3): i = 1 right leg, 2 left leg; j = 1 upper, 2 lower joint.
links:
  l11: 0.05   # m, right upper link
  l12: 0.05   # m, right lower link
  l21: 0.05   # m, left upper link
  l22: 0.05   # m, left lower link
  l3: 0.07    # m, hip bar between the two hip joints

# Joint limits in radians. Upper (hip servo) joints bend in [-pi/4, 0], lower (knee servo)
# joints in [0, pi/4] (45 degrees of travel each, the paper's conservative limits).
joints:
  right_hip_joint:  {symbol: delta11, lower: -0.7853981633974483, upper: 0.0}
  right_knee_joint: {symbol: delta12, lower: 0.0, upper: 0.7853981633974483}
  left_hip_joint:   {symbol: delta21, lower: -0.7853981633974483, upper: 0.0}
  left_knee_joint:  {symbol: delta22, lower: 0.0, upper: 0.7853981633974483}

# Masses as far as known (kg). The hip was weighed (paper); the servos are 9 g hobby servos.
# Printed parts get their mass from mesh volume x density in the URDF generator.
masses:
  hip: 0.172        # kg, main body incl. electronics (paper)
  servo: 0.009      # kg, each of the four 9 g servos

# Servo model of the twin (paper, section II-E: found experimentally).
servo_model:
  max_torque: 0.2              # N m, peak
  max_speed: 0.8726646259971648  # rad/s (50 deg/s)

# Keyframe sequences: the most keyframes one sequence may hold. The firmware keeps two of them in
# its 2 KB SRAM (the stored sequence and the upload being staged beside it, 7 bytes a keyframe) so
# that an upload replaces the stored sequence only once complete and valid, at every size: 100
# is what fits with the stack margin (firmware/README.md); SAVE's EEPROM takes up to 144.
# Keyframe times: the firmware stores each keyframe as the time step since the one before (and
# keyframe 0 as its time since the start), a u16 of milliseconds: no step may be longer than
# 65.535 s. That bounds every keyframe time too, to max_keyframes x max_dt = 6553.5 s, far
# inside the int32 seconds of a ROS Duration (which would wrap at 2^31 s).
sequence:
  max_keyframes: 100
  max_dt: 65.535   # s, longest time from one keyframe to the next (and from t = 0 to keyframe 0)
