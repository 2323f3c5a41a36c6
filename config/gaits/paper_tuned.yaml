# paper_tuned: derived from paper.yaml by `watschel-sim tune --amplitudes` (docs/walk.md).
# Keyframes lean_right_first, slide_back_first, lean_left, slide_back_left, lean_right, slide_back_right: alpha x0.63, stepp_diff_1 and stepp_diff_2 x1.15, hip_z +0.5 mm
# (the others, stand_up, stand_down, as in the source). Every candidate passed watschel_ik.inverse (grid IK):
# unreachable ones were rejected, never clamped.
# stepp_diff in the authors' sign (hip-end x minus foot x, docs/sequence.md): the signs were flipped with
# paper.yaml's, the values are the ones the search found (lean_left from paper.yaml's earlier 0.0149, x1.15).
# Search: cross-entropy, seed 2, 40 generations x 24, elite 6, durations [0.02, 0.5] s, alpha_scale [0.5, 1.2],
# step_scale [0.5, 1.3], hip_z_offset [-0.005, 0.005] m, generation 0 around profile 'sim' (log-std 0.2), foot default.
# Score (worst 5 s distance over 7 twins, nominal and friction/mass/servo speed x0.9/x1.1): 56.2 mm; nominal 79.7 mm in 5 s = 1.59 cm/s.
name: paper_tuned
keyframes:
  stand_up:         {hip_z: 0.083, alpha: 0, stepp_diff_1: -0.005, stepp_diff_2: -0.005}
  lean_right_first: {hip_z: 0.0835, alpha: 0.189, stepp_diff_1: -0.00575, stepp_diff_2: -0.00575}
  slide_back_first: {hip_z: 0.0785, alpha: 0.189, stepp_diff_1: 0, stepp_diff_2: -0.023}
  lean_left:        {hip_z: 0.0835, alpha: -0.189, stepp_diff_1: 0.017135, stepp_diff_2: -0.00575}
  slide_back_left:  {hip_z: 0.0785, alpha: -0.189, stepp_diff_1: -0.023, stepp_diff_2: 0}
  lean_right:       {hip_z: 0.0785, alpha: 0.189, stepp_diff_1: 0, stepp_diff_2: 0.023}
  slide_back_right: {hip_z: 0.0785, alpha: 0.189, stepp_diff_1: 0, stepp_diff_2: 0}
  stand_down:       {hip_z: 0.083, alpha: 0, stepp_diff_1: -0.005, stepp_diff_2: -0.005}

sequence:
  start: [stand_up, lean_right_first, slide_back_first]
  cycle: [lean_left, slide_back_left, lean_right, slide_back_right]
  end: [stand_down]
  cycles: 6

profiles:
  real:
    note: the source gait's real-robot timing (not tuned for these keyframes)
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
    note: tuned in the twin by `watschel-sim tune` (cross-entropy search over 6 segment durations and 3 keyframe amplitudes; docs/walk.md)
    durations:
      stand_up: 0.3
      lean_right_first: 0.021
      slide_back_first: 0.035
      lean_left: 0.114
      slide_back_left: 0.037
      lean_right: 0.056
      slide_back_right: 0.02
      stand_down: 0.3
    tuning:
      method: cross-entropy, seed 2, 40 generations x 24 candidates, elite 6, bounds [0.02, 0.5] s, rounded to 1 ms
      foot: default
      generation_0_seeds: the start profile below and profile 'real' (keyframes unchanged), then samples around the start profile (log-std 0.2)
      start_profile: {lean_right_first: 0.025, slide_back_first: 0.042, lean_left: 0.116, slide_back_left: 0.037, lean_right: 0.083, slide_back_right: 0.033}
      episode_s: 5
      perturbations: [nominal, friction x0.9, friction x1.1, mass x0.9, mass x1.1, servo_speed x0.9, servo_speed x1.1]
      score: worst-case distance over the perturbations, a fall scores -1 m
      workers: 2
      score_m: 0.05619
      nominal_distance_m: 0.07969
      nominal_speed_m_s: 0.01594
      check_s: 30
      check_distance_m: 0.46252
      check_min_distance_m: 0.33935  # worst twin
      candidates_evaluated: 960
      fastest_nominal_distance_m: 0.10396  # best nominal candidate, worst case -0.02036 m
      amplitude_search: {alpha_scale: [0.5, 1.2], step_scale: [0.5, 1.3], hip_z_offset: [-0.005, 0.005], local: 0.2}
      amplitudes: {alpha_scale: 0.63, step_scale: 1.15, hip_z_offset: 0.0005}
      rejected_unreachable: 175
      distances_m: {'nominal': 0.07969, 'friction x0.9': 0.08198, 'friction x1.1': 0.07750, 'mass x0.9': 0.06950, 'mass x1.1': 0.09171, 'servo_speed x0.9': 0.05619, 'servo_speed x1.1': 0.11889}
