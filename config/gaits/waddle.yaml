# Waddle: the paper's rocking gait with the lean and the foot move in separate keyframes (beyond the paper;
# docs/walk.md "The waddle gait"). Same IK variables and sign convention as paper.yaml:
#   hip_z [m] hip-centre height (eq. 5); alpha [rad] roll of the hip bar, > 0 leans right over the right foot;
#   stepp_diff_i [m] hip-end x minus foot x of leg i (1 right, 2 left), = sum_j l_ij sin delta_ij (eqs. 2, 3).
# Why: in the twin a swing foot leaves the floor only when the roll is thrown past the pose (the IK keeps both
# feet down in every keyframe, eqs. 5-6). A pure roll from -alpha to +alpha commanded faster than the joints can
# follow throws the body over the standing foot and lifts the other one (`watschel-sim throw`); the paper's lean
# keyframes also move the feet and change hip_z, so their joints travel further and, at the same servo speed,
# throw less. Here the feet move only after the throw, while the swing foot is in the air:
#   lean_right   roll to +alpha (0.2 rad), feet where they are: the left foot is thrown off the floor
#   swing_left   still leaning right: the left foot goes from 6 mm behind its hip end to 6 mm in front,
#                the standing right foot from 6 mm in front to 6 mm behind (the body moves 12 mm forward)
#   lean_left, swing_right: the same, mirrored.
# `ready` places the feet without a lean; the first lean and swing have their own names (and durations)
# because the first throw starts from alpha = 0, every later one from the other side.
name: waddle
keyframes:
  stand_up:         {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.005, stepp_diff_2: -0.005}
  ready:            {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.006, stepp_diff_2: 0.006}
  lean_right_first: &lean_right {hip_z: 0.083, alpha: 0.2, stepp_diff_1: -0.006, stepp_diff_2: 0.006}
  swing_left_first: &swing_left {hip_z: 0.083, alpha: 0.2, stepp_diff_1: 0.006, stepp_diff_2: -0.006}
  lean_left:        {hip_z: 0.083, alpha: -0.2, stepp_diff_1: 0.006,  stepp_diff_2: -0.006}
  swing_right:      {hip_z: 0.083, alpha: -0.2, stepp_diff_1: -0.006, stepp_diff_2: 0.006}
  lean_right:       *lean_right
  swing_left:       *swing_left
  stand_down:       {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.005, stepp_diff_2: -0.005}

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
  search_200:
    note: 'the starting point of the speed_<S> searches: a hand search at 200 deg/s on the nominal twin only (300 random candidates, then cross-entropy from the best; docs/walk.md "The waddle gait"): `tune` from real finds no lifting candidate'
    durations: {stand_up: 0.3, ready: 0.339, lean_right_first: 0.099, swing_left_first: 0.098, lean_left: 0.102, swing_right: 0.574, lean_right: 0.111, swing_left: 0.51, stand_down: 0.3}
  speed_200:
    note: 'tuned for a 200 deg/s servo by `watschel-sim tune --servo-speed 200` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.444
      lean_right_first: 0.097
      swing_left_first: 0.097
      lean_left: 0.109
      swing_right: 0.724
      lean_right: 0.107
      swing_left: 0.515
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 200.0
      foot: default
      generation_0_seeds: profiles speed_200, search_200, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 1.7796
      score_m: 0.0238
      nominal_distance_m: 0.02558
      nominal_speed_m_s: 0.00512
      reach_min: 0.634
      clearance_min_m: 0.00188
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.02558, fell: false, reach_min: 0.648, clearance_min_m: 0.0021}, friction x0.7: {distance_m: 0.02706, fell: false, reach_min: 0.648, clearance_min_m: 0.0021}, friction x1.3: {distance_m: 0.02524, fell: false, reach_min: 0.648, clearance_min_m: 0.0021}, mass x0.9: {distance_m: 0.0238, fell: false, reach_min: 0.654, clearance_min_m: 0.00188}, mass x1.1: {distance_m: 0.02921, fell: false, reach_min: 0.641, clearance_min_m: 0.00228}, servo_speed x0.8: {distance_m: 0.02579, fell: false, reach_min: 0.634, clearance_min_m: 0.00204}, servo_speed x1.2: {distance_m: 0.02603, fell: false, reach_min: 0.657, clearance_min_m: 0.00215}, latency 1 frames: {distance_m: 0.0251, fell: false, reach_min: 0.648, clearance_min_m: 0.0021}, latency 2 frames: {distance_m: 0.02472, fell: false, reach_min: 0.648, clearance_min_m: 0.0021}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 1, lifting_on_every_twin: 75, best_clearance_when_reaching: {reach_min: 0.844, clearance_min_m: -0.00005, durations: {ready: 0.5, lean_right_first: 0.3, swing_left_first: 0.3, lean_left: 0.3, swing_right: 0.3, lean_right: 0.3, swing_left: 0.3}}, best_reach_when_lifting: {reach_min: 0.628, clearance_min_m: 0.00214, durations: {ready: 0.405, lean_right_first: 0.096, swing_left_first: 0.093, lean_left: 0.107, swing_right: 0.552, lean_right: 0.105, swing_left: 0.57}}}
  speed_100:
    note: 'tuned for a 100 deg/s servo by `watschel-sim tune --servo-speed 100` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.375
      lean_right_first: 0.187
      swing_left_first: 0.225
      lean_left: 0.216
      swing_right: 0.386
      lean_right: 0.221
      swing_left: 0.304
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 100.0
      foot: default
      generation_0_seeds: profiles speed_100, search_200, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 8.948
      score_m: 0.01204
      nominal_distance_m: 0.01348
      nominal_speed_m_s: 0.0027
      reach_min: 0.8
      clearance_min_m: 0.00001
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.01348, fell: false, reach_min: 0.814, clearance_min_m: 0.00001}, friction x0.7: {distance_m: 0.01454, fell: false, reach_min: 0.83, clearance_min_m: 0.00001}, friction x1.3: {distance_m: 0.01204, fell: false, reach_min: 0.8, clearance_min_m: 0.00001}, mass x0.9: {distance_m: 0.0131, fell: false, reach_min: 0.817, clearance_min_m: 0.00002}, mass x1.1: {distance_m: 0.01315, fell: false, reach_min: 0.811, clearance_min_m: 0.00001}, servo_speed x0.8: {distance_m: 0.01308, fell: false, reach_min: 0.81, clearance_min_m: 0.00001}, servo_speed x1.2: {distance_m: 0.01381, fell: false, reach_min: 0.817, clearance_min_m: 0.00001}, latency 1 frames: {distance_m: 0.01325, fell: false, reach_min: 0.814, clearance_min_m: 0.00001}, latency 2 frames: {distance_m: 0.01305, fell: false, reach_min: 0.814, clearance_min_m: 0.00001}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 43, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.8, clearance_min_m: 0.00001, durations: {ready: 0.375, lean_right_first: 0.187, swing_left_first: 0.225, lean_left: 0.216, swing_right: 0.386, lean_right: 0.221, swing_left: 0.304}}, best_reach_when_lifting: null}
  speed_400:
    note: 'tuned for a 400 deg/s servo by `watschel-sim tune --servo-speed 400` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.464
      lean_right_first: 0.096
      swing_left_first: 0.105
      lean_left: 0.108
      swing_right: 0.682
      lean_right: 0.115
      swing_left: 0.579
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 400.0
      foot: default
      generation_0_seeds: profiles speed_400, search_200, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 1.4705
      score_m: 0.02122
      nominal_distance_m: 0.02339
      nominal_speed_m_s: 0.00468
      reach_min: 0.662
      clearance_min_m: 0.00216
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.02339, fell: false, reach_min: 0.67, clearance_min_m: 0.00233}, friction x0.7: {distance_m: 0.0243, fell: false, reach_min: 0.67, clearance_min_m: 0.00233}, friction x1.3: {distance_m: 0.02286, fell: false, reach_min: 0.67, clearance_min_m: 0.00237}, mass x0.9: {distance_m: 0.02122, fell: false, reach_min: 0.676, clearance_min_m: 0.00216}, mass x1.1: {distance_m: 0.02639, fell: false, reach_min: 0.663, clearance_min_m: 0.00262}, servo_speed x0.8: {distance_m: 0.02373, fell: false, reach_min: 0.662, clearance_min_m: 0.00239}, servo_speed x1.2: {distance_m: 0.02355, fell: false, reach_min: 0.674, clearance_min_m: 0.0024}, latency 1 frames: {distance_m: 0.02329, fell: false, reach_min: 0.67, clearance_min_m: 0.00233}, latency 2 frames: {distance_m: 0.02345, fell: false, reach_min: 0.67, clearance_min_m: 0.00233}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 1, lifting_on_every_twin: 72, best_clearance_when_reaching: {reach_min: 0.846, clearance_min_m: -0.00005, durations: {ready: 0.5, lean_right_first: 0.3, swing_left_first: 0.3, lean_left: 0.3, swing_right: 0.3, lean_right: 0.3, swing_left: 0.3}}, best_reach_when_lifting: {reach_min: 0.662, clearance_min_m: 0.00227, durations: {ready: 0.404, lean_right_first: 0.096, swing_left_first: 0.093, lean_left: 0.109, swing_right: 0.539, lean_right: 0.103, swing_left: 0.649}}}
  speed_600:
    note: 'tuned for a 600 deg/s servo by `watschel-sim tune --servo-speed 600` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.342
      lean_right_first: 0.096
      swing_left_first: 0.102
      lean_left: 0.102
      swing_right: 0.62
      lean_right: 0.116
      swing_left: 0.606
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 600.0
      foot: default
      generation_0_seeds: profiles speed_600, search_200, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 1.3628
      score_m: 0.03554
      nominal_distance_m: 0.03788
      nominal_speed_m_s: 0.00758
      reach_min: 0.675
      clearance_min_m: 0.00189
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.03788, fell: false, reach_min: 0.684, clearance_min_m: 0.00207}, friction x0.7: {distance_m: 0.04015, fell: false, reach_min: 0.684, clearance_min_m: 0.00213}, friction x1.3: {distance_m: 0.03673, fell: false, reach_min: 0.684, clearance_min_m: 0.00212}, mass x0.9: {distance_m: 0.03554, fell: false, reach_min: 0.69, clearance_min_m: 0.00189}, mass x1.1: {distance_m: 0.04744, fell: false, reach_min: 0.675, clearance_min_m: 0.00247}, servo_speed x0.8: {distance_m: 0.03744, fell: false, reach_min: 0.679, clearance_min_m: 0.00213}, servo_speed x1.2: {distance_m: 0.03794, fell: false, reach_min: 0.687, clearance_min_m: 0.0021}, latency 1 frames: {distance_m: 0.03836, fell: false, reach_min: 0.684, clearance_min_m: 0.00207}, latency 2 frames: {distance_m: 0.03822, fell: false, reach_min: 0.684, clearance_min_m: 0.00207}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 1, lifting_on_every_twin: 72, best_clearance_when_reaching: {reach_min: 0.846, clearance_min_m: -0.00005, durations: {ready: 0.5, lean_right_first: 0.3, swing_left_first: 0.3, lean_left: 0.3, swing_right: 0.3, lean_right: 0.3, swing_left: 0.3}}, best_reach_when_lifting: {reach_min: 0.672, clearance_min_m: 0.00212, durations: {ready: 0.464, lean_right_first: 0.096, swing_left_first: 0.105, lean_left: 0.108, swing_right: 0.682, lean_right: 0.115, swing_left: 0.579}}}
  speed_50:
    note: 'tuned for a 50 deg/s servo by `watschel-sim tune --servo-speed 50` (constrained search over 7 segment durations on the robustness set of config/robustness.yaml; docs/walk.md): INFEASIBLE: the least-violating candidate found'
    durations:
      stand_up: 0.3
      ready: 0.437
      lean_right_first: 0.355
      swing_left_first: 0.234
      lean_left: 0.393
      swing_right: 0.248
      lean_right: 0.39
      swing_left: 0.29
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 0, 8 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 50.0
      foot: default
      generation_0_seeds: profiles speed_50, search_200, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: false
      violation: 9.0034
      score_m: 0.00225
      nominal_distance_m: 0.00325
      nominal_speed_m_s: 0.00065
      reach_min: 0.796
      clearance_min_m: 0.0
      check_s: 30.0
      candidates_evaluated: 160
      twin_outcomes: {nominal: {distance_m: 0.00325, fell: false, reach_min: 0.807, clearance_min_m: 0.0}, friction x0.7: {distance_m: 0.00435, fell: false, reach_min: 0.823, clearance_min_m: 0.0}, friction x1.3: {distance_m: 0.00225, fell: false, reach_min: 0.796, clearance_min_m: 0.0}, mass x0.9: {distance_m: 0.00326, fell: false, reach_min: 0.811, clearance_min_m: 0.0}, mass x1.1: {distance_m: 0.00311, fell: false, reach_min: 0.806, clearance_min_m: 0.0}, servo_speed x0.8: {distance_m: 0.00376, fell: false, reach_min: 0.8, clearance_min_m: 0.0}, servo_speed x1.2: {distance_m: 0.00326, fell: false, reach_min: 0.812, clearance_min_m: 0.0}, latency 1 frames: {distance_m: 0.00343, fell: false, reach_min: 0.807, clearance_min_m: 0.0}, latency 2 frames: {distance_m: 0.00361, fell: false, reach_min: 0.807, clearance_min_m: 0.0}}
      trade_off: {candidates: 160, feasible: 0, reaching_on_every_twin: 29, lifting_on_every_twin: 0, best_clearance_when_reaching: {reach_min: 0.801, clearance_min_m: -0.00001, durations: {ready: 0.574, lean_right_first: 0.307, swing_left_first: 0.243, lean_left: 0.406, swing_right: 0.245, lean_right: 0.408, swing_left: 0.261}}, best_reach_when_lifting: null}
  speed_400_kp10:
    note: "for a STIFF servo only (kp 10 N m/rad, kv 0.09: the top of twin.yaml's plausible range, not measured) at 400 deg/s: meets every constraint on the 9 twins with that servo; with the twin's nominal kp 3 it does not (docs/walk.md \"The waddle gait\")"
    durations:
      stand_up: 0.3
      ready: 0.394
      lean_right_first: 0.098
      swing_left_first: 0.136
      lean_left: 0.131
      swing_right: 0.694
      lean_right: 0.121
      swing_left: 0.653
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 1, 16 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 400.0
      foot: default
      generation_0_seeds: profiles speed_400, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: true
      violation: 0.0
      score_m: 0.03988
      nominal_distance_m: 0.04654
      nominal_speed_m_s: 0.00931
      reach_min: 0.803
      clearance_min_m: 0.00217
      check_s: 30.0
      check_distance_m: 0.26834
      check_min_distance_m: 0.24344
      candidates_evaluated: 320
      twin_outcomes: {nominal: {distance_m: 0.04654, fell: false, reach_min: 0.81, clearance_min_m: 0.00236}, friction x0.7: {distance_m: 0.05004, fell: false, reach_min: 0.81, clearance_min_m: 0.00243}, friction x1.3: {distance_m: 0.04565, fell: false, reach_min: 0.81, clearance_min_m: 0.00231}, mass x0.9: {distance_m: 0.03988, fell: false, reach_min: 0.81, clearance_min_m: 0.00253}, mass x1.1: {distance_m: 0.04681, fell: false, reach_min: 0.811, clearance_min_m: 0.00221}, servo_speed x0.8: {distance_m: 0.0414, fell: false, reach_min: 0.803, clearance_min_m: 0.00217}, servo_speed x1.2: {distance_m: 0.04398, fell: false, reach_min: 0.815, clearance_min_m: 0.0025}, latency 1 frames: {distance_m: 0.04625, fell: false, reach_min: 0.81, clearance_min_m: 0.00236}, latency 2 frames: {distance_m: 0.04604, fell: false, reach_min: 0.81, clearance_min_m: 0.00236}}
      trade_off: {candidates: 320, feasible: 4, reaching_on_every_twin: 34, lifting_on_every_twin: 125, best_clearance_when_reaching: {reach_min: 0.8, clearance_min_m: 0.00223, durations: {ready: 0.394, lean_right_first: 0.098, swing_left_first: 0.116, lean_left: 0.121, swing_right: 0.654, lean_right: 0.113, swing_left: 0.593}}, best_reach_when_lifting: {reach_min: 0.803, clearance_min_m: 0.00217, durations: {ready: 0.394, lean_right_first: 0.098, swing_left_first: 0.136, lean_left: 0.131, swing_right: 0.694, lean_right: 0.121, swing_left: 0.653}}}
      servo: {kp_n_m_per_rad: 10.0, kv_n_m_s_per_rad: 0.09, source: 'a servo_identified.yaml written by hand (what-if, not identified on a servo)'}
      rerun: "cp -r config /tmp/cfg_stiff && printf 'servo: {kp: 10.0, kv: 0.09}\\n' > /tmp/cfg_stiff/servo_identified.yaml && WATSCHEL_CONFIG_DIR=/tmp/cfg_stiff watschel-sim tune --gait /tmp/cfg_stiff/gaits/waddle.yaml --profile speed_400 --servo-speed 400 --generations 16 --population 20 --elite 5 --seed 1 --workers 2 --local 0.1 --write-profile long_400 (after the 8-generation seed-0 search from speed_400, docs/walk.md)"
  speed_600_kp10:
    note: "for a STIFF servo only (kp 10 N m/rad, kv 0.09: the top of twin.yaml's plausible range, not measured) at 600 deg/s: meets every constraint on the 9 twins with that servo; with the twin's nominal kp 3 it does not (docs/walk.md \"The waddle gait\")"
    durations:
      stand_up: 0.3
      ready: 0.359
      lean_right_first: 0.1
      swing_left_first: 0.111
      lean_left: 0.128
      swing_right: 0.82
      lean_right: 0.133
      swing_left: 0.564
      stand_down: 0.3
    tuning:
      method: constrained cross-entropy, seed 1, 16 generations x 20 candidates, elite 5, bounds [0.04, 2] s, rounded to 1 ms
      servo_speed_deg_s: 600.0
      foot: default
      generation_0_seeds: profiles speed_600, real where present (clipped into the box), reach seeds x[1.0, 1.3, 1.7], then log-uniform samples
      constraints: {min_segment_frames: 2, min_segment_s: 0.04, reach_min: 0.8, clearance_min_m: 0.002, distance: '> 0 m on every twin, no fall'}
      episode_s: 5.0
      twins: [nominal, friction x0.7, friction x1.3, mass x0.9, mass x1.1, servo_speed x0.8, servo_speed x1.2, latency 1 frames, latency 2 frames]
      rank: feasible first by worst-case distance, then infeasible by summed normalised violation
      feasible: true
      violation: 0.0
      score_m: 0.04229
      nominal_distance_m: 0.04673
      nominal_speed_m_s: 0.00935
      reach_min: 0.806
      clearance_min_m: 0.00331
      check_s: 30.0
      check_distance_m: 0.18546
      check_min_distance_m: 0.16802
      candidates_evaluated: 320
      twin_outcomes: {nominal: {distance_m: 0.04673, fell: false, reach_min: 0.807, clearance_min_m: 0.00374}, friction x0.7: {distance_m: 0.04846, fell: false, reach_min: 0.807, clearance_min_m: 0.00392}, friction x1.3: {distance_m: 0.04593, fell: false, reach_min: 0.807, clearance_min_m: 0.00363}, mass x0.9: {distance_m: 0.04229, fell: false, reach_min: 0.806, clearance_min_m: 0.00401}, mass x1.1: {distance_m: 0.04896, fell: false, reach_min: 0.808, clearance_min_m: 0.00331}, servo_speed x0.8: {distance_m: 0.0479, fell: false, reach_min: 0.806, clearance_min_m: 0.0037}, servo_speed x1.2: {distance_m: 0.04671, fell: false, reach_min: 0.808, clearance_min_m: 0.00389}, latency 1 frames: {distance_m: 0.04667, fell: false, reach_min: 0.807, clearance_min_m: 0.00374}, latency 2 frames: {distance_m: 0.04659, fell: false, reach_min: 0.807, clearance_min_m: 0.00374}}
      trade_off: {candidates: 320, feasible: 31, reaching_on_every_twin: 76, lifting_on_every_twin: 100, best_clearance_when_reaching: {reach_min: 0.801, clearance_min_m: 0.00374, durations: {ready: 0.321, lean_right_first: 0.097, swing_left_first: 0.13, lean_left: 0.131, swing_right: 0.73, lean_right: 0.136, swing_left: 0.568}}, best_reach_when_lifting: {reach_min: 0.82, clearance_min_m: 0.00205, durations: {ready: 0.313, lean_right_first: 0.1, swing_left_first: 0.124, lean_left: 0.135, swing_right: 0.782, lean_right: 0.142, swing_left: 0.514}}}
      servo: {kp_n_m_per_rad: 10.0, kv_n_m_s_per_rad: 0.09, source: 'a servo_identified.yaml written by hand (what-if, not identified on a servo)'}
      rerun: "cp -r config /tmp/cfg_stiff && printf 'servo: {kp: 10.0, kv: 0.09}\\n' > /tmp/cfg_stiff/servo_identified.yaml && WATSCHEL_CONFIG_DIR=/tmp/cfg_stiff watschel-sim tune --gait /tmp/cfg_stiff/gaits/waddle.yaml --profile speed_600 --servo-speed 600 --generations 16 --population 20 --elite 5 --seed 1 --workers 2 --local 0.1 --write-profile long_600 (after the 8-generation seed-0 search from speed_600, docs/walk.md)"
