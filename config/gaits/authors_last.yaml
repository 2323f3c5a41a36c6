# The authors' last walking gait: their last keyframe set (commits dd32044 to 6d9291b) played their final
# way (commit 6d9291b, "Even better values!"), from their workspace (../shared/FACTS.md), in SI and the
# authors' sign convention (config/gaits/paper.yaml explains the variables and the conversion:
# stepp_diff_1 = x_com + step_diff[0], stepp_diff_2 = -step_diff[1]). Their [alpha, x_com, step_diff, z] (cm):
#   stand up    [0, -0.5, [0, 0.5], 8.3]      lean right  [0.2, -0.5, [0, 0.5], 7.9]
#   slide back  [0.2, 0, [0, 2.0], 7.6]       lean left   [-0.2, 1.5, [0, 0.5], 7.9]
#   slide back  [-0.2, -2.0, [0, -2.0], 7.6]  lean right  [0.2, 0, [0, -2.0], 7.6]
#   slide back  [0.2, 0, [0, 0], 7.6]         stand up    as the first
# Six of the eight are out of reach as written (their grid search silently returned a nearby pose); the
# values below are the nearest reachable ones, one variable moved to its reach at the others' values:
#   lean_right_first: stepp_diff_1 -0.0050 -> -0.003043 (l_1 = 7.351 cm: delta11 at its limit -45 deg)
#   slide_back_first: hip_z 0.0760 -> 0.076255 (l_1 = 7.045 cm is shorter than the folded leg, 7.071 cm)
#   lean_left:        stepp_diff_2 -0.0050 -> -0.003043 (l_2 = 7.351 cm: delta21 at its limit -45 deg)
#   slide_back_left:  hip_z 0.0760 -> 0.076255 (left leg folded) and stepp_diff_2 0.0200 -> 0 (the folded leg)
#   lean_right:       hip_z 0.0760 -> 0.076255 (right leg folded)
#   slide_back_right: hip_z 0.0760 -> 0.076255 (right leg folded)
# tests/test_authors_poses.py compares the pulses with the ones their code sent (FACTS.md); they differ
# where their search clamped otherwise (lean_left, slide_back_left; docs/sequence.md lists the differences).
name: authors_last
keyframes:
  stand_up:              &stand_up {hip_z: 0.083, alpha: 0.0,  stepp_diff_1: -0.005,    stepp_diff_2: -0.005}
  stand_up_hold:         *stand_up
  lean_right_first:      {hip_z: 0.079,    alpha: 0.2,  stepp_diff_1: -0.003043, stepp_diff_2: -0.005}
  slide_back_first:      &slide_back_first {hip_z: 0.076255, alpha: 0.2,  stepp_diff_1: 0.0, stepp_diff_2: -0.020}
  slide_back_first_hold: *slide_back_first
  lean_left:             &lean_left {hip_z: 0.079,    alpha: -0.2, stepp_diff_1: 0.015,     stepp_diff_2: -0.003043}
  lean_left_hold:        *lean_left
  slide_back_left:       &slide_back_left {hip_z: 0.076255, alpha: -0.2, stepp_diff_1: -0.020,    stepp_diff_2: 0.0}
  slide_back_left_hold:  *slide_back_left
  lean_right:            &lean_right {hip_z: 0.076255, alpha: 0.2,  stepp_diff_1: 0.0,       stepp_diff_2: 0.020}
  lean_right_hold:       *lean_right
  slide_back_right:      &slide_back_right {hip_z: 0.076255, alpha: 0.2,  stepp_diff_1: 0.0,       stepp_diff_2: 0.0}
  slide_back_right_hold: *slide_back_right
  stand_down:            *stand_up

# Played as the authors' Play button did: the eight keyframes once (cycles: 1). A `_hold` keyframe repeats
# the pose before it (a YAML alias: the values are written once); its duration is the hold.
sequence:
  start: [stand_up, stand_up_hold, lean_right_first, slide_back_first, slide_back_first_hold]
  cycle: [lean_left, lean_left_hold, slide_back_left, slide_back_left_hold, lean_right, lean_right_hold, slide_back_right, slide_back_right_hold]
  end: [stand_down]
  cycles: 1

# Timing profiles: per keyframe, the segment duration (s) to move into it from the previous one.
profiles:
  real:
    note: >-
      the authors' final playing method (commit 6d9291b): one keyframe per message, each a move of 0.4 s,
      the next sent after sleeps [0.6, 0.4, 0.88, 0.9, 0.70, 0.7, 1.5, 0] s (FACTS.md): each move is 0.4 s,
      each _hold the sleep minus 0.4 s (none after lean_right_first, sleep 0.4 s, nor after stand_down, the
      last). Repeated cycles (walk --duration) hold 1.1 s after slide_back_right, the authors' wait before
      stand_down; their one pass has no second cycle.
    durations:
      stand_up: 0.4
      stand_up_hold: 0.2
      lean_right_first: 0.4
      slide_back_first: 0.4
      slide_back_first_hold: 0.48
      lean_left: 0.4
      lean_left_hold: 0.5
      slide_back_left: 0.4
      slide_back_left_hold: 0.3
      lean_right: 0.4
      lean_right_hold: 0.3
      slide_back_right: 0.4
      slide_back_right_hold: 1.1
      stand_down: 0.4
