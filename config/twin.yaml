# Parameters of the MuJoCo twin (watschel_sim). SI units, MuJoCo 4.0.1.
# Geometry, masses, joint limits and the servo's nominal 0.2 N m / 50 deg/s come from config/watschel.yaml,
# contact parameters per foot design from config/feet.yaml; this file holds only what the twin adds.
# urdf/generate.py writes these values into the MuJoCo model (urdf/watschel.xml, urdf/scene.xml,
# urdf/feet/): after editing, regenerate (tests/test_urdf.py fails on stale files). The servo model,
# `standing` and the fall thresholds are also read at run time (watschel_sim.model.load_twin_config).
physics:
  timestep: 0.001        # s; 1 ms resolves the 0.1 s "slide back" segments and the foot impacts
  integrator: implicitfast
  iterations: 50         # constraint solver (Newton) iterations per step
  ls_iterations: 20
  # Constraint islands: the robot is one kinematic tree, so every constraint is in one island. Without
  # island discovery the solve is bit for bit the same (bench/sim.py, tests/test_batch.py) and a step
  # costs about 9 % less (docs/sim.md, "Where a step goes").
  islands: false
  cone: elliptic         # friction cone; elliptic is exact and here faster than pyramidal (36 vs 44 rows)
  # Joint equality (mimic) constraints: stiff, so the parallel links stay parallel (< 1e-3 rad).
  equality_solref: [0.002, 1.0]          # [timeconst s (>= 2 timesteps), dampratio]
  equality_solimp: [0.99, 0.999, 0.001, 0.5, 2]
servo:
  # The hobby-servo model (watschel_sim.model.ServoModel, docs/sim.md "Servo model"). Each 1 ms step
  # the servo receives the pulse of the servo frame `latency_frames` frames back, ignores a pulse
  # that differs by less than `deadband` from the one it acts on, moves its set point toward that
  # pulse's angle at most at the speed limit, and applies torque = clamp(kp (set point - q) - kv qdot,
  # +-torque limit). Speed limit and torque limit: config/watschel.yaml servo_model (50 deg/s and
  # 0.2 N m, the paper's twin). A config/servo_identified.yaml written by `watschel-sim identify`
  # replaces these nominal values in the twin (not in the generated MJCF, which holds these).
  kp: 3.0                # N m / rad: the 0.2 N m saturate at 0.2/kp = 3.8 deg of error
  kv: 0.05               # N m s / rad: damping ratio about 1 on the armature below (2 sqrt(kp armature) = 0.049)
  deadband: 0            # us: not modelled by the paper's twin; identify it (docs/sim.md) or see its range
  latency_frames: 0      # frames: an analog servo acts on each pulse as it arrives
  # Reflected rotor inertia of a 9 g servo: rotor about 3e-9 kg m^2 x gear ratio^2 (about 270^2).
  armature: 2.0e-4       # kg m^2
  damping: 1.0e-3        # N m s / rad, gearbox viscous friction
  # Plausible range [low, high] of each parameter: the uncertainty that robustness sets and the
  # identification work in. Every nominal and identified value must lie inside.
  ranges:
    # rad/s, 50 to 600 deg/s. Low: the paper's 50 deg/s, found in its x100-scaled twin, which may
    # not have scaled gravity (then it ran sqrt(100) = 10 x slower than the robot; docs/sim.md).
    # High: 9 g analog servos (SG90 class) are sold at 0.1-0.12 s per 60 deg unloaded, 500-600 deg/s.
    speed: [0.8726646259971648, 10.471975511965978]
    # N m: SG90-class datasheets give 1.5-1.8 kgf cm stall at 4.8 V, 2.2 at 6 V (0.15-0.22 N m);
    # the paper's twin used 0.2; low end for a sagging supply.
    torque: [0.1, 0.25]
    # N m / rad: full torque at 11.5 deg (1) to 1.1 deg (10) of error; no datasheet gives it.
    kp: [1.0, 10.0]
    # N m s / rad: damping ratio 0.3 to 3 on the armature; no datasheet gives it.
    kv: [0.015, 0.15]
    # us: SG90-class datasheets state a dead band width of 5-10 us.
    deadband: [0, 10]
    # frames: 0 for an analog servo; digital servos and filtered inputs lag up to about 2 frames.
    latency_frames: [0, 2]
mimic:
  armature: 1.0e-6       # kg m^2, regularises the light parallel-link joints
  damping: 1.0e-4        # N m s / rad, pivot friction
# The standing keyframe (IK variables, the paper's idle pose "stand up"): hip_z m, alpha rad, stepp_diff_i m
# (hip-end x minus foot x: each foot 5 mm ahead of its hip end; delta = -37.2/30.3 deg, FACTS.md).
standing: {hip_z: 0.083, alpha: 0.0, stepp_diff_1: -0.005, stepp_diff_2: -0.005}
# A run ends early with `fell` when the hip bar tilts past fall_tilt from upright or its centre
# drops below fall_height; `blew_up` when the state turns non-finite or MuJoCo reports bad accelerations.
fall_tilt: 1.0           # rad (57 deg); the gait leans |alpha| <= 0.3 rad
fall_height: 0.04        # m; standing, the hip centre is about 0.093 m above the floor
