# Parameters of the MuJoCo twin (watschel_sim). SI units, MuJoCo 4.0.1.
# Geometry, masses, joint limits and the servo's 0.2 N m / 50 deg/s come from config/watschel.yaml,
# contact parameters per foot design from config/feet.yaml; this file holds only what the twin adds.
# urdf/generate.py writes these values into the MuJoCo model (urdf/watschel.xml, urdf/scene.xml,
# urdf/feet/): after editing, regenerate (tests/test_urdf.py fails on stale files). `standing` and
# the fall thresholds are also read at run time (watschel_sim.model.load_twin_config).
physics:
  timestep: 0.001        # s; 1 ms resolves the 0.1 s "slide back" segments and the foot impacts
  integrator: implicitfast
  iterations: 50         # constraint solver (Newton) iterations per step
  ls_iterations: 20
  cone: elliptic         # friction cone; elliptic is exact and here faster than pyramidal (36 vs 44 rows)
  # Joint equality (mimic) constraints: stiff, so the parallel links stay parallel (< 1e-3 rad).
  equality_solref: [0.002, 1.0]          # [timeconst s (>= 2 timesteps), dampratio]
  equality_solimp: [0.99, 0.999, 0.001, 0.5, 2]
servo:
  # Position servo: torque = clamp(kp (target - q) - kv qdot, +-max_torque). kp saturates the
  # 0.2 N m at 0.2/kp = 3.8 deg of error; damping ratio 1 (kv from the joint's inertia).
  kp: 3.0                # N m / rad
  dampratio: 1.0
  # Reflected rotor inertia of a 9 g servo: rotor about 3e-9 kg m^2 x gear ratio^2 (about 270^2).
  armature: 2.0e-4       # kg m^2
  damping: 1.0e-3        # N m s / rad, gearbox viscous friction
mimic:
  armature: 1.0e-6       # kg m^2, regularises the light parallel-link joints
  damping: 1.0e-4        # N m s / rad, pivot friction
# The standing keyframe (IK variables, the paper's idle pose "stand up"): hip_z m, alpha rad, stepp_diff_i m.
standing: {hip_z: 0.083, alpha: 0.0, stepp_diff_1: 0.005, stepp_diff_2: 0.005}
# A run ends early with `fell` when the hip bar tilts past fall_tilt from upright or its centre
# drops below fall_height; `blew_up` when the state turns non-finite or MuJoCo reports bad accelerations.
fall_tilt: 1.0           # rad (57 deg); the gait leans |alpha| <= 0.3 rad
fall_height: 0.04        # m; standing, the hip centre is about 0.093 m above the floor
