# Printed-part and servo dimensions of Watschel (SI: m, kg/m^3), the CAD side of the URDF.
# urdf/generate.py builds every mesh, mass and inertia from this file, config/watschel.yaml
# (link lengths l11..l3, joint limits, hip and servo masses, servo model) and config/feet.yaml
# (sole shapes and materials). Never edit watschel.urdf or meshes/ by hand: regenerate.
density:
  pla: 1240.0   # kg/m^3, printed PLA parts (issue 4: about 1.24 g/cm^3)
  tpu: 1210.0   # kg/m^3, TPU feet (about 1.21 g/cm^3)

# Hip bar (main body, mass = masses.hip of config/watschel.yaml, spread over this box).
hip:
  depth: 0.030    # x; its y extent is l3 (config/watschel.yaml), hip joint to hip joint
  height: 0.022   # z

# 9 g hobby servo body (SG90 class, mass = masses.servo); the output shaft is the joint axis (y).
servo:
  size: [0.0222, 0.0227, 0.0118]  # x (length), y (along the shaft), z

# Leg link bars (PLA), pivot to pivot = l_ij; they overhang each pivot by `overhang`.
link:
  width: 0.008        # x
  thickness: 0.004    # y
  overhang: 0.004
  outboard: 0.004     # y distance of the bar's mid-plane outboard of the joint origin

# Knee servo bracket (PLA), holds the knee servo; kept parallel to the hip bar by the linkage.
knee_bracket:
  size: [0.026, 0.004, 0.016]

# Parallel support bars (PLA): the second bar of each parallelogram (paper Fig. 7). Their pivots
# sit at `offset` from the main pivots (hip end, knee), so bar and link stay parallel.
support:
  offset: [-0.010, 0.0, 0.0]  # x, y, z of the support pivot relative to the main pivot
  width: 0.004
  thickness: 0.003
  outboard: 0.009
  pin_size: [0.003, 0.005, 0.003]  # the pin closing each parallelogram at its lower pivot
