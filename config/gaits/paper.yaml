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
  speed_600:
    note: 'tuned for a 600 deg/s servo by `watschel-sim tune --servo-speed 600` (constrained search over 6 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      lean_right_first: 0.157
      slide_back_first: 0.451
      lean_left: 0.474
      slide_back_left: 0.222
      lean_right: 0.298
      slide_back_right: 1.307
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 10 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 600.0
      foot: default
      generation_0_seeds: profiles speed_600, sim, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.6316
      score_m: 0.01348
      nominal_distance_m: 0.01437
      nominal_speed_m_s: 0.00287
      reach_min: 0.831
      clearance_min_m: 0.00005
      check_s: 30.0
      candidates_evaluated: 200
      twin_outcomes: {nominal: {distance_m: 0.01437, fell: false, reach_min: 0.835, clearance_min_m: 0.00006}, friction x0.7: {distance_m: 0.01382, fell: false, reach_min: 0.834, clearance_min_m: 0.00014}, friction x1.3: {distance_m: 0.01457, fell: false, reach_min: 0.835, clearance_min_m: 0.00011}, mass x0.9: {distance_m: 0.01348, fell: false, reach_min: 0.831, clearance_min_m: 0.00011}, mass x1.1: {distance_m: 0.01942, fell: false, reach_min: 0.839, clearance_min_m: 0.00005}, servo_speed x0.8: {distance_m: 0.01442, fell: false, reach_min: 0.832, clearance_min_m: 0.00008}, servo_speed x1.2: {distance_m: 0.01364, fell: false, reach_min: 0.838, clearance_min_m: 0.00007}, latency 1 frames: {distance_m: 0.01445, fell: false, reach_min: 0.835, clearance_min_m: 0.00006}, latency 2 frames: {distance_m: 0.01453, fell: false, reach_min: 0.835, clearance_min_m: 0.00006}}
      trade_off: {candidates: 200, feasible: 0, reaching_on_every_twin: 156, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.813, clearance_min_m: 0.00005, durations: {lean_right_first: 0.146, slide_back_first: 0.489, lean_left: 0.454, slide_back_left: 0.217, lean_right: 0.348, slide_back_right: 0.96}}, best_reach_when_lifting: null}
  speed_400:
    note: 'tuned for a 400 deg/s servo by `watschel-sim tune --servo-speed 400` (constrained search over 6 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      lean_right_first: 0.15
      slide_back_first: 0.442
      lean_left: 0.555
      slide_back_left: 0.242
      lean_right: 0.333
      slide_back_right: 1.136
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 10 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 400.0
      foot: default
      generation_0_seeds: profiles speed_400, sim, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.6199
      score_m: 0.01202
      nominal_distance_m: 0.01298
      nominal_speed_m_s: 0.0026
      reach_min: 0.812
      clearance_min_m: 0.00006
      check_s: 30.0
      candidates_evaluated: 200
      twin_outcomes: {nominal: {distance_m: 0.01298, fell: false, reach_min: 0.818, clearance_min_m: 0.00009}, friction x0.7: {distance_m: 0.01475, fell: false, reach_min: 0.818, clearance_min_m: 0.00008}, friction x1.3: {distance_m: 0.01257, fell: false, reach_min: 0.818, clearance_min_m: 0.00008}, mass x0.9: {distance_m: 0.01202, fell: false, reach_min: 0.815, clearance_min_m: 0.0001}, mass x1.1: {distance_m: 0.0153, fell: false, reach_min: 0.82, clearance_min_m: 0.00006}, servo_speed x0.8: {distance_m: 0.01335, fell: false, reach_min: 0.812, clearance_min_m: 0.00008}, servo_speed x1.2: {distance_m: 0.01324, fell: false, reach_min: 0.823, clearance_min_m: 0.00009}, latency 1 frames: {distance_m: 0.01308, fell: false, reach_min: 0.818, clearance_min_m: 0.00009}, latency 2 frames: {distance_m: 0.01318, fell: false, reach_min: 0.818, clearance_min_m: 0.00009}}
      trade_off: {candidates: 200, feasible: 0, reaching_on_every_twin: 149, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.812, clearance_min_m: 0.00006, durations: {lean_right_first: 0.15, slide_back_first: 0.442, lean_left: 0.555, slide_back_left: 0.242, lean_right: 0.333, slide_back_right: 1.136}}, best_reach_when_lifting: null}
  speed_200:
    note: 'tuned for a 200 deg/s servo by `watschel-sim tune --servo-speed 200` (constrained search over 6 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      lean_right_first: 0.16
      slide_back_first: 0.302
      lean_left: 0.248
      slide_back_left: 0.493
      lean_right: 0.305
      slide_back_right: 0.99
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 10 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 200.0
      foot: default
      generation_0_seeds: profiles speed_200, sim, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.2669
      score_m: 0.01046
      nominal_distance_m: 0.01604
      nominal_speed_m_s: 0.00321
      reach_min: 0.797
      clearance_min_m: 0.00011
      check_s: 30.0
      candidates_evaluated: 200
      twin_outcomes: {nominal: {distance_m: 0.01604, fell: false, reach_min: 0.807, clearance_min_m: 0.00018}, friction x0.7: {distance_m: 0.01678, fell: false, reach_min: 0.808, clearance_min_m: 0.00015}, friction x1.3: {distance_m: 0.01438, fell: false, reach_min: 0.807, clearance_min_m: 0.00017}, mass x0.9: {distance_m: 0.01469, fell: false, reach_min: 0.805, clearance_min_m: 0.00015}, mass x1.1: {distance_m: 0.01677, fell: false, reach_min: 0.81, clearance_min_m: 0.00017}, servo_speed x0.8: {distance_m: 0.01046, fell: false, reach_min: 0.797, clearance_min_m: 0.00011}, servo_speed x1.2: {distance_m: 0.01608, fell: false, reach_min: 0.814, clearance_min_m: 0.00018}, latency 1 frames: {distance_m: 0.01534, fell: false, reach_min: 0.807, clearance_min_m: 0.00018}, latency 2 frames: {distance_m: 0.01411, fell: false, reach_min: 0.807, clearance_min_m: 0.00018}}
      trade_off: {candidates: 200, feasible: 0, reaching_on_every_twin: 92, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.809, clearance_min_m: 0.00008, durations: {lean_right_first: 0.178, slide_back_first: 0.251, lean_left: 0.25, slide_back_left: 0.46, lean_right: 0.323, slide_back_right: 0.358}}, best_reach_when_lifting: null}
  speed_100:
    note: 'tuned for a 100 deg/s servo by `watschel-sim tune --servo-speed 100` (constrained search over 6 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      lean_right_first: 0.281
      slide_back_first: 0.258
      lean_left: 0.78
      slide_back_left: 0.486
      lean_right: 0.411
      slide_back_right: 0.24
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 10 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 100.0
      foot: default
      generation_0_seeds: profiles speed_100, sim, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.9925
      score_m: 0.00593
      nominal_distance_m: 0.00888
      nominal_speed_m_s: 0.00178
      reach_min: 0.812
      clearance_min_m: -0.00001
      check_s: 30.0
      candidates_evaluated: 200
      twin_outcomes: {nominal: {distance_m: 0.00888, fell: false, reach_min: 0.831, clearance_min_m: 0.0}, friction x0.7: {distance_m: 0.01056, fell: false, reach_min: 0.841, clearance_min_m: 0.0}, friction x1.3: {distance_m: 0.00593, fell: false, reach_min: 0.823, clearance_min_m: 0.0}, mass x0.9: {distance_m: 0.00883, fell: false, reach_min: 0.834, clearance_min_m: 0.0}, mass x1.1: {distance_m: 0.00842, fell: false, reach_min: 0.828, clearance_min_m: 0.0}, servo_speed x0.8: {distance_m: 0.0071, fell: false, reach_min: 0.812, clearance_min_m: -0.00001}, servo_speed x1.2: {distance_m: 0.00903, fell: false, reach_min: 0.836, clearance_min_m: 0.00001}, latency 1 frames: {distance_m: 0.00894, fell: false, reach_min: 0.831, clearance_min_m: 0.0}, latency 2 frames: {distance_m: 0.009, fell: false, reach_min: 0.831, clearance_min_m: 0.0}}
      trade_off: {candidates: 200, feasible: 0, reaching_on_every_twin: 100, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.824, clearance_min_m: -0.00001, durations: {lean_right_first: 0.287, slide_back_first: 0.252, lean_left: 0.898, slide_back_left: 0.497, lean_right: 0.425, slide_back_right: 0.241}}, best_reach_when_lifting: null}
  speed_50:
    note: 'tuned for a 50 deg/s servo by `watschel-sim tune --servo-speed 50` (constrained search over 6 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      lean_right_first: 0.473
      slide_back_first: 0.325
      lean_left: 1.822
      slide_back_left: 0.735
      lean_right: 1.669
      slide_back_right: 0.576
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 10 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 50.0
      foot: default
      generation_0_seeds: profiles speed_50, sim, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 9.1648
      score_m: 0.00478
      nominal_distance_m: 0.00612
      nominal_speed_m_s: 0.00122
      reach_min: 0.776
      clearance_min_m: -0.00006
      check_s: 30.0
      candidates_evaluated: 200
      twin_outcomes: {nominal: {distance_m: 0.00612, fell: false, reach_min: 0.892, clearance_min_m: -0.00003}, friction x0.7: {distance_m: 0.00827, fell: false, reach_min: 0.899, clearance_min_m: -0.00001}, friction x1.3: {distance_m: 0.00478, fell: false, reach_min: 0.886, clearance_min_m: -0.00006}, mass x0.9: {distance_m: 0.00586, fell: false, reach_min: 0.891, clearance_min_m: -0.00002}, mass x1.1: {distance_m: 0.00634, fell: false, reach_min: 0.893, clearance_min_m: -0.00005}, servo_speed x0.8: {distance_m: 0.00584, fell: false, reach_min: 0.776, clearance_min_m: -0.00003}, servo_speed x1.2: {distance_m: 0.00614, fell: false, reach_min: 0.899, clearance_min_m: -0.00002}, latency 1 frames: {distance_m: 0.00602, fell: false, reach_min: 0.892, clearance_min_m: -0.00003}, latency 2 frames: {distance_m: 0.00592, fell: false, reach_min: 0.892, clearance_min_m: -0.00003}}
      trade_off: {candidates: 200, feasible: 0, reaching_on_every_twin: 43, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.808, clearance_min_m: -0.00007, durations: {lean_right_first: 0.679, slide_back_first: 0.35, lean_left: 1.628, slide_back_left: 0.697, lean_right: 1.875, slide_back_right: 0.555}}, best_reach_when_lifting: null}
