# Foot designs of the twin (paper, section II-G and Fig. 13), read by urdf/generate.py: sole meshes,
# masses, and one MuJoCo model per design with its contact parameters (`default` in urdf/watschel.xml
# and urdf/scene.xml, the others in urdf/feet/); Twin(foot=...) loads that file, so regenerate after
# editing. SI units. Each sole is a prism along x whose cross-section is a circular arc in the y-z
# plane, faceted into `facets` flat faces (paper Fig. 12: 10 faces), so the foot touches a flat floor
# along a line parallel to x.
#   sole.length   m, along x (the contact line), centred under the ankle
#   sole.width    m, along y, centred on the leg
#   sole.height   m, lowest sole point below the ankle (the end of the lower link)
#   sole.radius   m, radius of the arc; smaller = rounder, rolls sideways more easily
#   sole.offset   m, the arc's lowest point outboard of the leg (0 = symmetric foot)
#   contact.friction  [sliding, torsional, rolling] (MuJoCo geom friction; feet have priority 1,
#                     so these values, not the floor's, govern foot-floor contacts)
#   contact.solref    [timeconst s, dampratio]: contact stiffness/damping (larger timeconst = softer)
#   contact.solimp    MuJoCo impedance [d0, dwidth, width m, midpoint, power]
# Friction: PLA slides on a wooden/laminate table with mu about 0.3 (printed PLA against hard smooth
# surfaces: 0.2-0.4); TPU (Shore 95A) grips hard surfaces with mu about 0.7 (0.5-0.9); TPU on a rubber
# or EVA mat about 1.0. The paper: PLA slipped, TPU improved grip, TPU on the soft mat did not slip.
# These are literature-typical values, not measured on Watschel: measure with a tilting plane
# (mu = tan of the slip angle) and replace.
default: tpu_mat
facets: 10
designs:
  pla_table:
    description: first design, rigid asymmetric PLA foot on the bare table (Fig. 13, initial feet)
    material: pla
    surface: table
    sole: {length: 0.045, width: 0.022, height: 0.010, radius: 0.025, offset: 0.004}
    contact: {friction: [0.3, 0.005, 0.0001], solref: [0.002, 1.0], solimp: [0.95, 0.99, 0.001, 0.5, 2]}
  tpu_table:
    description: the same asymmetric design printed in TPU, on the table (Fig. 13, top left)
    material: tpu
    surface: table
    sole: {length: 0.045, width: 0.022, height: 0.010, radius: 0.025, offset: 0.004}
    contact: {friction: [0.7, 0.005, 0.0001], solref: [0.004, 1.0], solimp: [0.9, 0.99, 0.001, 0.5, 2]}
  tpu_symmetric:
    description: symmetric TPU foot, on the table (Fig. 13, bottom left); more grip, less stable
    material: tpu
    surface: table
    sole: {length: 0.045, width: 0.022, height: 0.010, radius: 0.025, offset: 0.0}
    contact: {friction: [0.7, 0.005, 0.0001], solref: [0.004, 1.0], solimp: [0.9, 0.99, 0.001, 0.5, 2]}
  tpu_mat:
    description: final design, asymmetric TPU foot on the soft mat (Fig. 13, bottom right)
    material: tpu
    surface: mat
    sole: {length: 0.045, width: 0.022, height: 0.010, radius: 0.025, offset: 0.004}
    contact: {friction: [1.0, 0.005, 0.0001], solref: [0.010, 1.0], solimp: [0.8, 0.99, 0.002, 0.5, 2]}
