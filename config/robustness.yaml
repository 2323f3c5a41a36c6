# The robustness set and the constraints of `watschel-sim tune --servo-speed S` and `watschel-sim robustness`
# (watschel_sim.episodes.load_robustness; docs/walk.md "Tuning per servo speed"). Issue 11 item 5: a timing
# profile counts only where it walks on every twin of this set while meeting every constraint below.
constraints:
  min_segment_frames: 2    # servo frames (config/servos.yaml frame_period, 20 ms): every tuned segment >= 40 ms
  reach_min: 0.8           # keyframe reach (walk.keyframe_reach) of every commanded segment, on every twin
  clearance_min_m: 0.002   # m: the swing foot's sole clears the floor by this in every step (walk.foot_clearance)
  # and the 5 s distance must be > 0 (forward) on every twin, with no fall
# What the tuner aims for on the nominal twin (it is reported, not a constraint): the paper's 3.5 cm in 5 s,
# and no fall in a 30 s episode on any twin of the set (the tuner's long check).
goal:
  distance_m: 0.035
  episode_s: 5.0
  check_s: 30.0
# The twins: factors around the nominal twin (friction and mass of config/feet.yaml and watschel.yaml, the
# servo speed around the nominal speed S being tuned for) and the servo latency in frames (absolute).
# `twins: one_at_a_time` varies one factor at a time (nominal + 2 per factor + the latencies other than the
# nominal's: 9 twins): every candidate of the search is played on all of them, so this is what one
# generation costs. `watschel-sim robustness --corners` plays the corners (every combination of the
# extreme levels, 2 x 2 x 2 x 2 = 16 twins) as a check of the result, not as a search constraint:
# 16 + 1 twins per candidate would make a search of a few hundred candidates per speed take about 2x longer.
twins: one_at_a_time
levels:
  friction: [0.7, 1.3]      # x the sole's sliding friction (a TPU sole on wood, dusty or clean tiles)
  mass: [0.9, 1.1]          # x every body's mass and inertia (print infill, cables, screws)
  servo_speed: [0.8, 1.2]   # x the nominal servo speed S (unit scatter, supply voltage)
  latency_frames: [0, 1, 2] # frames; twin.yaml servo.ranges.latency_frames (analog 0, digital/filtered up to 2)
