# Waddle: the paper's rocking gait with the lean and the foot move in separate keyframes (beyond the paper;
# docs/walk.md "The waddle gait"). Same IK variables and sign convention as paper.yaml:
#   hip_z [m] hip-centre height (eq. 5); alpha [rad] roll of the hip bar, > 0 leans right over the right foot;
#   stepp_diff_i [m] hip-end x minus foot x of leg i (1 right, 2 left), = sum_j l_ij sin delta_ij (eqs. 2, 3).
# Why: in the twin a swing foot leaves the floor only when the roll is thrown past the pose (the IK keeps both
# feet down in every keyframe, eqs. 5-6). A pure roll from -alpha to +alpha commanded a little faster than the
# joints can follow throws the body over the standing foot and lifts the other one (`watschel-sim throw`); the
# paper's lean keyframes also move the feet and change hip_z, so their joints travel further and, at the same
# servo speed, throw less. Here the feet move only after the throw, while the swing foot is in the air:
#   lean_right   roll to +alpha (0.287 rad), feet where they are: the left foot is thrown off the floor
#   swing_left   still leaning right: the left foot goes from 6.5 mm behind its hip end to 6.5 mm in front,
#                the standing right foot from 6.5 mm in front to 6.5 mm behind (the body moves 13 mm forward)
#   lean_left, swing_right: the same, mirrored.
# The first throw starts from alpha = 0, with half the roll to gain: `ready` puts the feet together under the
# hip ends and lowers the hip to 0.082 m, where the legs reach a larger lean (0.336 rad, eqs. 6-11), and
# lean_right_first throws to it; swing_left_first then takes the cycle's pose (hip_z 0.0845 m, 0.287 rad).
# The amplitudes come from examples/search_waddle.py (docs/walk.md "The waddle gait": the runs and their seeds),
# the speed_<S> timings from `watschel-sim tune --servo-speed S`.
name: waddle
keyframes:
  stand_up:         {hip_z: 0.083, alpha: 0.0, stepp_diff_1: -0.005, stepp_diff_2: -0.005}
  ready:            {hip_z: 0.082, alpha: 0.0, stepp_diff_1: 0.0, stepp_diff_2: 0.0}
  lean_right_first: {hip_z: 0.082, alpha: 0.336, stepp_diff_1: 0.0, stepp_diff_2: 0.0}
  swing_left_first: &swing_left {hip_z: 0.0845, alpha: 0.287, stepp_diff_1: 0.0065, stepp_diff_2: -0.0065}
  lean_left:        {hip_z: 0.0845, alpha: -0.287, stepp_diff_1: 0.0065, stepp_diff_2: -0.0065}
  swing_right:      {hip_z: 0.0845, alpha: -0.287, stepp_diff_1: -0.0065, stepp_diff_2: 0.0065}
  lean_right:       {hip_z: 0.0845, alpha: 0.287, stepp_diff_1: -0.0065, stepp_diff_2: 0.0065}
  swing_left:       *swing_left
  stand_down:       {hip_z: 0.083, alpha: 0.0, stepp_diff_1: -0.005, stepp_diff_2: -0.005}

# Played as: start once, cycle `cycles` times, end once.
sequence:
  start: [stand_up, ready, lean_right_first, swing_left_first]
  cycle: [lean_left, swing_right, lean_right, swing_left]
  end: [stand_down]
  cycles: 6

# Timing profiles: per keyframe, the segment duration (s) to move into it from the previous one.
profiles:
  real:
    note: 'untuned starting point: 0.3 s per segment, the authors'' real-robot lean time (FACTS.md)'
    durations: {stand_up: 0.3, ready: 0.5, lean_right_first: 0.3, swing_left_first: 0.3, lean_left: 0.3, swing_right: 0.3, lean_right: 0.3, swing_left: 0.3, stand_down: 0.3}
  search_400:
    note: 'the starting point of the speed_<S> tunings: examples/search_waddle.py --servo-speed 400 --seed 5 --generations 10 --episode 30 --sd 0.05 --start 0.289,0.34,0.0065,0.0845,0.33,0.148,0.287,0.213,0.307,0.0815,0.0005 (docs/walk.md "The waddle gait"): every constraint over 30 s on all 9 twins, the only one of its 240 candidates (run as a scratch copy of the same algorithm before the script was committed; its start came from earlier 5 s and 15 s runs, docs/walk.md)'
    durations: {stand_up: 0.3, ready: 0.329, lean_right_first: 0.151, swing_left_first: 0.309, lean_left: 0.205, swing_right: 0.315, lean_right: 0.205, swing_left: 0.315, stand_down: 0.3}
  speed_400:
    note: 'tuned for a 400 deg/s servo by `watschel-sim tune --servo-speed 400` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): meets every constraint'
    durations:
      stand_up: 0.3
      ready: 0.329
      lean_right_first: 0.151
      swing_left_first: 0.309
      lean_left: 0.205
      swing_right: 0.315
      lean_right: 0.205
      swing_left: 0.315
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 400.0
      foot: default
      generation_0_seeds: profiles speed_400, search_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 15.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: true
      violation: 0.0
      score_m: 0.15775
      nominal_distance_m: 0.17851
      nominal_speed_m_s: 0.0119
      reach_min: 0.805
      clearance_min_m: 0.00207
      check_s: 30.0
      check_distance_m: 0.36806
      check_min_distance_m: 0.32779
      check_reach_min: 0.805
      check_clearance_min_m: 0.00207
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.17851, fell: false, reach_min: 0.811, clearance_min_m: 0.00248}, friction x0.7: {distance_m: 0.17465, fell: false, reach_min: 0.811, clearance_min_m: 0.00215}, friction x1.3: {distance_m: 0.17894, fell: false, reach_min: 0.811, clearance_min_m: 0.00261}, mass x0.9: {distance_m: 0.15775, fell: false, reach_min: 0.81, clearance_min_m: 0.00207}, mass x1.1: {distance_m: 0.20024, fell: false, reach_min: 0.81, clearance_min_m: 0.00243}, servo_speed x0.8: {distance_m: 0.18052, fell: false, reach_min: 0.805, clearance_min_m: 0.00238}, servo_speed x1.2: {distance_m: 0.17708, fell: false, reach_min: 0.815, clearance_min_m: 0.00237}, latency 1 frames: {distance_m: 0.1781, fell: false, reach_min: 0.811, clearance_min_m: 0.00248}, latency 2 frames: {distance_m: 0.1773, fell: false, reach_min: 0.811, clearance_min_m: 0.00248}}
      trade_off: {candidates: 160, feasible: 1, reaching_on_every_twin: 36, lifting_on_every_twin: 1, best_clearance_when_reaching: {reach_min: 0.805, clearance_min_m: 0.00207, durations: {ready: 0.329, lean_right_first: 0.151, swing_left_first: 0.309, lean_left: 0.205, swing_right: 0.315, lean_right: 0.205, swing_left: 0.315}}, best_reach_when_lifting: {reach_min: 0.805, clearance_min_m: 0.00207, durations: {ready: 0.329, lean_right_first: 0.151, swing_left_first: 0.309, lean_left: 0.205, swing_right: 0.315, lean_right: 0.205, swing_left: 0.315}}}
  speed_600:
    note: 'tuned for a 600 deg/s servo by `watschel-sim tune --servo-speed 600` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): meets every constraint'
    durations:
      stand_up: 0.3
      ready: 0.329
      lean_right_first: 0.151
      swing_left_first: 0.309
      lean_left: 0.205
      swing_right: 0.315
      lean_right: 0.205
      swing_left: 0.315
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 600.0
      foot: default
      generation_0_seeds: profiles speed_600, search_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 15.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: true
      violation: 0.0
      score_m: 0.15195
      nominal_distance_m: 0.17469
      nominal_speed_m_s: 0.01165
      reach_min: 0.81
      clearance_min_m: 0.00201
      check_s: 30.0
      check_distance_m: 0.3598
      check_min_distance_m: 0.31575
      check_reach_min: 0.81
      check_clearance_min_m: 0.00201
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.17469, fell: false, reach_min: 0.817, clearance_min_m: 0.00219}, friction x0.7: {distance_m: 0.17116, fell: false, reach_min: 0.82, clearance_min_m: 0.00201}, friction x1.3: {distance_m: 0.17475, fell: false, reach_min: 0.811, clearance_min_m: 0.00236}, mass x0.9: {distance_m: 0.15195, fell: false, reach_min: 0.818, clearance_min_m: 0.00205}, mass x1.1: {distance_m: 0.19852, fell: false, reach_min: 0.81, clearance_min_m: 0.00223}, servo_speed x0.8: {distance_m: 0.17708, fell: false, reach_min: 0.815, clearance_min_m: 0.00237}, servo_speed x1.2: {distance_m: 0.17166, fell: false, reach_min: 0.817, clearance_min_m: 0.00213}, latency 1 frames: {distance_m: 0.17428, fell: false, reach_min: 0.817, clearance_min_m: 0.00219}, latency 2 frames: {distance_m: 0.17359, fell: false, reach_min: 0.817, clearance_min_m: 0.00219}}
      trade_off: {candidates: 160, feasible: 1, reaching_on_every_twin: 68, lifting_on_every_twin: 1, best_clearance_when_reaching: {reach_min: 0.81, clearance_min_m: 0.00201, durations: {ready: 0.329, lean_right_first: 0.151, swing_left_first: 0.309, lean_left: 0.205, swing_right: 0.315, lean_right: 0.205, swing_left: 0.315}}, best_reach_when_lifting: {reach_min: 0.81, clearance_min_m: 0.00201, durations: {ready: 0.329, lean_right_first: 0.151, swing_left_first: 0.309, lean_left: 0.205, swing_right: 0.315, lean_right: 0.205, swing_left: 0.315}}}
  speed_200:
    note: 'tuned for a 200 deg/s servo by `watschel-sim tune --servo-speed 200` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.302
      lean_right_first: 0.153
      swing_left_first: 0.298
      lean_left: 0.214
      swing_right: 0.296
      lean_right: 0.218
      swing_left: 0.331
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 200.0
      foot: default
      generation_0_seeds: profiles speed_200, search_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 15.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 1.2243
      score_m: 0.13873
      nominal_distance_m: 0.1575
      nominal_speed_m_s: 0.0105
      reach_min: 0.72
      clearance_min_m: 0.00061
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.1575, fell: false, reach_min: 0.785, clearance_min_m: 0.00201}, friction x0.7: {distance_m: 0.15436, fell: false, reach_min: 0.785, clearance_min_m: 0.00174}, friction x1.3: {distance_m: 0.15775, fell: false, reach_min: 0.785, clearance_min_m: 0.00215}, mass x0.9: {distance_m: 0.13873, fell: false, reach_min: 0.784, clearance_min_m: 0.00173}, mass x1.1: {distance_m: 0.17505, fell: false, reach_min: 0.787, clearance_min_m: 0.00207}, servo_speed x0.8: {distance_m: 0.1555, fell: false, reach_min: 0.72, clearance_min_m: 0.00061}, servo_speed x1.2: {distance_m: 0.15716, fell: false, reach_min: 0.795, clearance_min_m: 0.00194}, latency 1 frames: {distance_m: 0.15924, fell: false, reach_min: 0.785, clearance_min_m: 0.00201}, latency 2 frames: {distance_m: 0.1609, fell: false, reach_min: 0.785, clearance_min_m: 0.00201}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 1, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.8, clearance_min_m: -0.00006, durations: {ready: 0.5, lean_right_first: 0.3, swing_left_first: 0.3, lean_left: 0.3, swing_right: 0.3, lean_right: 0.3, swing_left: 0.3}}, best_reach_when_lifting: null}
  speed_50:
    note: 'tuned for a 50 deg/s servo by `watschel-sim tune --servo-speed 50` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.298
      lean_right_first: 0.641
      swing_left_first: 0.31
      lean_left: 1.144
      swing_right: 0.297
      lean_right: 0.781
      swing_left: 0.433
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 50.0
      foot: default
      generation_0_seeds: profiles speed_50, speed_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 9.5993
      score_m: 0.00085
      nominal_distance_m: 0.00202
      nominal_speed_m_s: 0.0004
      reach_min: 0.795
      clearance_min_m: -0.00016
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.00202, fell: false, reach_min: 0.802, clearance_min_m: -0.00013}, friction x0.7: {distance_m: 0.00335, fell: false, reach_min: 0.813, clearance_min_m: -0.0001}, friction x1.3: {distance_m: 0.00085, fell: false, reach_min: 0.796, clearance_min_m: -0.00015}, mass x0.9: {distance_m: 0.00208, fell: false, reach_min: 0.809, clearance_min_m: -0.00011}, mass x1.1: {distance_m: 0.0019, fell: false, reach_min: 0.795, clearance_min_m: -0.00016}, servo_speed x0.8: {distance_m: 0.00204, fell: false, reach_min: 0.798, clearance_min_m: -0.00013}, servo_speed x1.2: {distance_m: 0.00202, fell: false, reach_min: 0.804, clearance_min_m: -0.00013}, latency 1 frames: {distance_m: 0.00214, fell: false, reach_min: 0.802, clearance_min_m: -0.00013}, latency 2 frames: {distance_m: 0.00225, fell: false, reach_min: 0.802, clearance_min_m: -0.00013}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 3, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.803, clearance_min_m: -0.00017, durations: {ready: 0.298, lean_right_first: 0.572, swing_left_first: 0.328, lean_left: 1.218, swing_right: 0.347, lean_right: 0.782, swing_left: 0.447}}, best_reach_when_lifting: null}
  speed_100:
    note: 'tuned for a 100 deg/s servo by `watschel-sim tune --servo-speed 100` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.343
      lean_right_first: 0.063
      swing_left_first: 2.0
      lean_left: 2.0
      swing_right: 0.725
      lean_right: 0.228
      swing_left: 1.945
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 100.0
      foot: default
      generation_0_seeds: profiles speed_100, speed_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.8545
      score_m: 0.00157
      nominal_distance_m: 0.00186
      nominal_speed_m_s: 0.00037
      reach_min: 0.066
      clearance_min_m: 0.00033
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.00186, fell: false, reach_min: 0.087, clearance_min_m: 0.00222}, friction x0.7: {distance_m: 0.00207, fell: false, reach_min: 0.087, clearance_min_m: 0.00214}, friction x1.3: {distance_m: 0.00176, fell: false, reach_min: 0.087, clearance_min_m: 0.00226}, mass x0.9: {distance_m: 0.0017, fell: false, reach_min: 0.092, clearance_min_m: 0.00227}, mass x1.1: {distance_m: 0.00202, fell: false, reach_min: 0.083, clearance_min_m: 0.0022}, servo_speed x0.8: {distance_m: 0.00157, fell: false, reach_min: 0.066, clearance_min_m: 0.00033}, servo_speed x1.2: {distance_m: 0.00231, fell: false, reach_min: 0.109, clearance_min_m: 0.00448}, latency 1 frames: {distance_m: 0.00173, fell: false, reach_min: 0.087, clearance_min_m: 0.00222}, latency 2 frames: {distance_m: 0.00161, fell: false, reach_min: 0.087, clearance_min_m: 0.00222}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 11, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.862, clearance_min_m: -0.00016, durations: {ready: 1.466, lean_right_first: 0.366, swing_left_first: 0.528, lean_left: 1.423, swing_right: 1.588, lean_right: 0.119, swing_left: 0.625}}, best_reach_when_lifting: null}
