# The paper's walking gait: eight keyframes in IK variables (paper, section II-E, Fig. 8), from the
# authors' workspace (../shared/FACTS.md, commit 839e65b), converted to SI in the authors' sign convention:
#   hip_z [m]        hip-centre height (= CoM_z, paper eq. 5)
#   alpha [rad]      roll of the hip bar about +x; alpha > 0 leans the body right, over the right foot
#   stepp_diff_i [m] x of the hip end of leg i minus x of foot i (i = 1 right, 2 left), = sum_j l_ij sin delta_ij
#                    (eqs. 2, 3); > 0 = foot behind its hip end, positive delta moves the foot toward -x
# Conversion from the authors' [alpha, x_com, step_diff, z] (cm): their solver feeds x_com + step_diff[0]
# to eq. 2 of their d[1] leg (the eq.-6 leg, the right one here) and -step_diff[1] to eq. 3 of their d[0]
# leg, so with step_diff[0] = 0: stepp_diff_1 = x_com + step_diff[0], stepp_diff_2 = -step_diff[1].
# The IK then gives their joint angles and, through config/servos.yaml, their pulses
# (tests/test_authors_poses.py; docs/sequence.md, "The authors' poses").
# Two authors' values are outside the joint limits (their grid search silently returned the nearest
# pose, marked * in FACTS' table); the values below are the nearest reachable ones, as their search found:
#   lean_left:       stepp_diff_1 0.0150 -> 0.014967 (l_1 = 9.771 cm: delta11 at its limit 0, delta12 = 17.42 deg;
#                    they got 1.497 cm, angles 0.0, 17.4)
#   slide_back_left: stepp_diff_2 0.0200 -> 0.000109 (l_2 = 7.082 cm is the nearly folded leg, |stepp_diff_2|
#                    <= 0.1095 mm; delta22 at its limit 45 deg, delta21 = -44.82 deg; they got +0.011 cm, -44.8, 45.0)
name: paper
keyframes:
  stand_up:          {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.005,   stepp_diff_2: -0.005}
  lean_right_first:  {hip_z: 0.083, alpha: 0.3,  stepp_diff_1: -0.005,   stepp_diff_2: -0.005}
  slide_back_first:  {hip_z: 0.078, alpha: 0.3,  stepp_diff_1: 0.0,      stepp_diff_2: -0.020}
  lean_left:         {hip_z: 0.083, alpha: -0.3, stepp_diff_1: 0.014967, stepp_diff_2: -0.005}
  slide_back_left:   {hip_z: 0.078, alpha: -0.3, stepp_diff_1: -0.020,   stepp_diff_2: 0.000109}
  lean_right:        {hip_z: 0.078, alpha: 0.3,  stepp_diff_1: 0.0,      stepp_diff_2: 0.020}
  slide_back_right:  {hip_z: 0.078, alpha: 0.3,  stepp_diff_1: 0.0,      stepp_diff_2: 0.0}
  stand_down:        {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.005,   stepp_diff_2: -0.005}

# Played as: start once, cycle `cycles` times, end once.
sequence:
  start: [stand_up, lean_right_first, slide_back_first]
  cycle: [lean_left, slide_back_left, lean_right, slide_back_right]
  end: [stand_down]
  cycles: 6

# Timing profiles: per keyframe, the segment duration (s) to move into it from the previous one.
# The joint states are the same for twin and robot; only the timing differs (paper, II-F).
profiles:
  real:
    note: authors' real-robot timing [0.3, 0.3, 0.1, 0.3, 0.1, 0.3, 0.1, 0.3] s (FACTS.md)
    durations:
      stand_up: 0.3
      lean_right_first: 0.3
      slide_back_first: 0.1
      lean_left: 0.3
      slide_back_left: 0.1
      lean_right: 0.3
      slide_back_right: 0.1
      stand_down: 0.3
  sim:
    note: tuned in the twin by `watschel-sim tune` (cross-entropy search over 6 segment durations; docs/walk.md)
    durations:
      stand_up: 0.3
      lean_right_first: 0.025
      slide_back_first: 0.042
      lean_left: 0.116
      slide_back_left: 0.037
      lean_right: 0.083
      slide_back_right: 0.033
      stand_down: 0.3
    tuning:
      method: cross-entropy, seed 1, 25 generations x 24 candidates, elite 6, bounds [0.02, 0.5] s, rounded to 1 ms
      foot: default
      generation_0_seeds: the start profile below and profile 'real', then log-uniform samples
      start_profile: {lean_right_first: 0.035, slide_back_first: 0.025, lean_left: 0.1, slide_back_left: 0.052, lean_right: 0.073, slide_back_right: 0.05}
      episode_s: 5
      perturbations: [nominal, friction x0.9, friction x1.1, mass x0.9, mass x1.1, servo_speed x0.9, servo_speed x1.1]
      score: worst-case distance over the perturbations, a fall scores -1 m
      workers: 2
      score_m: 0.03389
      nominal_distance_m: 0.04777
      nominal_speed_m_s: 0.00955
      check_s: 30
      check_distance_m: 0.30227
      candidates_evaluated: 600
      fastest_nominal_distance_m: 0.05442  # best nominal candidate, worst case -0.05633 m
