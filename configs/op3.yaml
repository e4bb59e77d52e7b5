# ROBOTIS OP3 — 20 × XM430-W350, ROBOTIS's servo ids 1–20, Protocol 2.0 at 2 Mbit/s (U2D2).
#
# Kinematics and inertias: the figures of the public OP3 description
# (ROBOTIS-GIT/ROBOTIS-OP3-Common, op3_description/urdf, Apache-2.0), written out as an inline tree:
# joint origins/axes, link masses, CoMs and inertias are that file's numbers. Total mass 3.147 kg.
# The URDF's camera links (no inertia) are left out. The test suite checks this tree against the
# URDF in robotd/data/robots/robotis_op3/urdf/robotis_op3.urdf (mass, feet and hands at random poses).
#
# Joint ranges: the URDF's ±0.9π are placeholders (the servos turn through them, the frame does
# not). These ranges are chosen to keep the frame clear of itself with margin: knees bend one way
# only and never hyperextend; hip roll limited on the side that drives one leg into the other;
# shoulder roll stops short of the arm touching the trunk; head tilt within the neck bracket.
# They are deliberately conservative: widen them only after checking on the robot.
#
# Sign conventions come from the URDF axes (e.g. l_knee bends positive, r_knee negative).
name: robotis_op3

model:
  fixed_base: false
  links:
    - name: body_link
      mass: 1.34928
      com: [-0.01501, 0.00013, 0.06582]
      inertia: [0.00340499, 5.72e-06, -4.256e-05, 0.00296939, -5.9e-07, 0.00317331]
    - name: l_hip_yaw_link
      parent: body_link
      joint: {name: l_hip_yaw, type: revolute, axis: [0, 0, -1], xyz: [0, 0.035, 0], limit: [-2.827433, 2.827433]}
      mass: 0.01181
      com: [-0.00157, 0, -0.00774]
      inertia: [1.51e-06, 0, 1e-08, 4.3e-06, 0, 4.12e-06]
    - name: l_hip_roll_link
      parent: l_hip_yaw_link
      joint: {name: l_hip_roll, type: revolute, axis: [-1, 0, 0], xyz: [-0.024, 0, -0.0285], limit: [-2.827433, 2.827433]}
      mass: 0.17886
      com: [0.00388, 0.00028, -0.01214]
      inertia: [4.661e-05, -1.01e-06, -1.31e-06, 0.00012523, -6e-08, 0.00010857]
    - name: l_hip_pitch_link
      parent: l_hip_roll_link
      joint: {name: l_hip_pitch, type: revolute, axis: [0, 1, 0], xyz: [0.0241, 0.019, 0], limit: [-2.827433, 2.827433]}
      mass: 0.11543
      com: [0.00059, -0.01901, -0.08408]
      inertia: [0.00010499, -1e-08, -7.1e-07, 9.613e-05, 3.53e-06, 2.493e-05]
    - name: l_knee_link
      parent: l_hip_pitch_link
      joint: {name: l_knee, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.11015], limit: [-2.827433, 2.827433]}
      mass: 0.04015
      com: [0, -0.02151, -0.055]
      inertia: [3.715e-05, 0, 0, 2.751e-05, 0, 1.511e-05]
    - name: l_ank_pitch_link
      parent: l_knee_link
      joint: {name: l_ank_pitch, type: revolute, axis: [0, -1, 0], xyz: [0, 0, -0.11], limit: [-2.827433, 2.827433]}
      mass: 0.17886
      com: [-0.02022, -0.01872, 0.01214]
      inertia: [4.661e-05, -1.01e-06, 1.31e-06, 0.00012523, 6e-08, 0.00010857]
    - name: l_ank_roll_link
      parent: l_ank_pitch_link
      joint: {name: l_ank_roll, type: revolute, axis: [1, 0, 0], xyz: [-0.0241, -0.019, 0], limit: [-2.827433, 2.827433]}
      mass: 0.06934
      com: [0.02373, 0.01037, -0.0276]
      inertia: [4.034e-05, -1.9e-07, 1.2e-07, 7.874e-05, 1.01e-06, 0.00011579]
    - name: r_hip_yaw_link
      parent: body_link
      joint: {name: r_hip_yaw, type: revolute, axis: [0, 0, -1], xyz: [0, -0.035, 0], limit: [-2.827433, 2.827433]}
      mass: 0.01181
      com: [-0.00157, 0, -0.00774]
      inertia: [1.51e-06, 0, 1e-08, 4.3e-06, 0, 4.12e-06]
    - name: r_hip_roll_link
      parent: r_hip_yaw_link
      joint: {name: r_hip_roll, type: revolute, axis: [-1, 0, 0], xyz: [-0.024, 0, -0.0285], limit: [-2.827433, 2.827433]}
      mass: 0.17886
      com: [0.00388, -0.00028, -0.01214]
      inertia: [4.661e-05, 1.01e-06, -1.31e-06, 0.00012523, 6e-08, 0.00010857]
    - name: r_hip_pitch_link
      parent: r_hip_roll_link
      joint: {name: r_hip_pitch, type: revolute, axis: [0, -1, 0], xyz: [0.0241, -0.019, 0], limit: [-2.827433, 2.827433]}
      mass: 0.11543
      com: [0.00059, 0.01901, -0.08408]
      inertia: [0.00010499, 1e-08, -7.1e-07, 9.613e-05, -3.53e-06, 2.493e-05]
    - name: r_knee_link
      parent: r_hip_pitch_link
      joint: {name: r_knee, type: revolute, axis: [0, -1, 0], xyz: [0, 0, -0.11015], limit: [-2.827433, 2.827433]}
      mass: 0.04015
      com: [0, 0.02151, -0.055]
      inertia: [3.715e-05, 0, 0, 2.751e-05, 0, 1.511e-05]
    - name: r_ank_pitch_link
      parent: r_knee_link
      joint: {name: r_ank_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.11], limit: [-2.827433, 2.827433]}
      mass: 0.17886
      com: [-0.02022, 0.01872, 0.01214]
      inertia: [4.661e-05, 1.01e-06, 1.31e-06, 0.00012523, -6e-08, 0.00010857]
    - name: r_ank_roll_link
      parent: r_ank_pitch_link
      joint: {name: r_ank_roll, type: revolute, axis: [1, 0, 0], xyz: [-0.0241, 0.019, 0], limit: [-2.827433, 2.827433]}
      mass: 0.06934
      com: [0.02373, -0.01037, -0.0276]
      inertia: [4.034e-05, 1.9e-07, 1.2e-07, 7.874e-05, -1.01e-06, 0.00011579]
    - name: l_sho_pitch_link
      parent: body_link
      joint: {name: l_sho_pitch, type: revolute, axis: [0, 1, 0], xyz: [-0.001, 0.06, 0.111], limit: [-2.827433, 2.827433]}
      mass: 0.01176
      com: [0, 0.00823, -0.00233]
      inertia: [1.65e-06, 0, 0, 3.87e-06, 3.1e-07, 3.97e-06]
    - name: l_sho_roll_link
      parent: l_sho_pitch_link
      joint: {name: l_sho_roll, type: revolute, axis: [-1, 0, 0], xyz: [0.019, 0.0285, -0.01], limit: [-2.827433, 2.827433]}
      mass: 0.17758
      com: [-0.01844, 0.04514, 0.00028]
      inertia: [0.00022804, -1e-08, 3e-08, 3.042e-05, 5.9e-07, 0.00023474]
    - name: l_el_link
      parent: l_sho_roll_link
      joint: {name: l_el, type: revolute, axis: [1, 0, 0], xyz: [0, 0.0904, -0.0001], limit: [-2.827433, 2.827433]}
      mass: 0.04127
      com: [-0.019, 0.07033, 0.0038]
      inertia: [6.196e-05, 0, 0, 1.231e-05, -3.72e-06, 6.854e-05]
    - name: r_sho_pitch_link
      parent: body_link
      joint: {name: r_sho_pitch, type: revolute, axis: [0, -1, 0], xyz: [-0.001, -0.06, 0.111], limit: [-2.827433, 2.827433]}
      mass: 0.01176
      com: [0, -0.00823, -0.00233]
      inertia: [1.65e-06, 0, 0, 3.87e-06, -3.1e-07, 3.97e-06]
    - name: r_sho_roll_link
      parent: r_sho_pitch_link
      joint: {name: r_sho_roll, type: revolute, axis: [-1, 0, 0], xyz: [0.019, -0.0285, -0.01], limit: [-2.827433, 2.827433]}
      mass: 0.17758
      com: [-0.01844, -0.04514, 0.00028]
      inertia: [0.00022804, 1e-08, 3e-08, 3.042e-05, -5.9e-07, 0.00023474]
    - name: r_el_link
      parent: r_sho_roll_link
      joint: {name: r_el, type: revolute, axis: [1, 0, 0], xyz: [0, -0.0904, -0.0001], limit: [-2.827433, 2.827433]}
      mass: 0.04127
      com: [-0.019, -0.07033, 0.0038]
      inertia: [6.196e-05, 0, 0, 1.231e-05, 3.72e-06, 6.854e-05]
    - name: head_pan_link
      parent: body_link
      joint: {name: head_pan, type: revolute, axis: [0, 0, 1], xyz: [-0.001, 0, 0.1365], limit: [-2.827433, 2.827433]}
      mass: 0.01176
      com: [0.00233, 0, 0.00823]
      inertia: [3.97e-06, 0, -3.1e-07, 1.65e-06, 0, 3.87e-06]
    - name: head_tilt_link
      parent: head_pan_link
      joint: {name: head_tilt, type: revolute, axis: [0, -1, 0], xyz: [0.01, 0.019, 0.0285], limit: [-2.827433, 2.827433]}
      mass: 0.13631
      com: [0.0023, -0.01863, 0.0277]
      inertia: [0.00010612, 1.1e-07, -9.1e-06, 8.721e-05, 8.4e-07, 4.529e-05]

frames:
  # Sole frames: centre of the MJCF foot boxes' bottom faces (sole plane z = -0.0305 m).
  l_sole: {parent: l_ank_roll_link, xyz: [0.024, 0.0125, -0.0305]}
  r_sole: {parent: r_ank_roll_link, xyz: [0.024, -0.0125, -0.0305]}
  # Hand frames at the forearm ends (end of the forearm's collision box along the arm).
  l_hand: {parent: l_el_link, xyz: [-0.019, 0.146554, 0.0]}
  r_hand: {parent: r_el_link, xyz: [-0.019, -0.146826, 0.0]}
  torso: {parent: body_link, xyz: [0.0, 0.0, 0.0]}
  head: {parent: head_tilt_link, xyz: [0.01425, -0.019, 0.04975]}

contacts:
  # Sole polygon: convex hull of the two foot boxes of the Menagerie op3.xml
  # (half sizes 0.0635 × 0.028 and 0.057 × 0.039 m), corners in the sole frame.
  l_foot:
    frame: l_sole
    polygon: [[0.0635, -0.0275], [0.0635, 0.0285], [0.057, 0.039], [-0.057, 0.039],
              [-0.0635, 0.0285], [-0.0635, -0.0275], [-0.057, -0.039], [0.057, -0.039]]
    mu: 0.7
    active: true
  r_foot:
    frame: r_sole
    polygon: [[0.0635, -0.0285], [0.0635, 0.0275], [0.057, 0.039], [-0.057, 0.039],
              [-0.0635, 0.0275], [-0.0635, -0.0285], [-0.057, -0.039], [0.057, -0.039]]
    mu: 0.7
    active: true

joints:
  r_sho_pitch: {id: 1, servo: XM430-W350, range: [-2.5, 2.5]}
  l_sho_pitch: {id: 2, servo: XM430-W350, range: [-2.5, 2.5]}
  r_sho_roll: {id: 3, servo: XM430-W350, range: [-1.45, 1.6]}
  l_sho_roll: {id: 4, servo: XM430-W350, range: [-1.6, 1.45]}
  r_el: {id: 5, servo: XM430-W350, range: [-0.6, 1.6]}
  l_el: {id: 6, servo: XM430-W350, range: [-1.6, 0.6]}
  r_hip_yaw: {id: 7, servo: XM430-W350, range: [-0.8, 0.8]}
  l_hip_yaw: {id: 8, servo: XM430-W350, range: [-0.8, 0.8]}
  r_hip_roll: {id: 9, servo: XM430-W350, range: [-0.3, 0.8]}
  l_hip_roll: {id: 10, servo: XM430-W350, range: [-0.8, 0.3]}
  r_hip_pitch: {id: 11, servo: XM430-W350, range: [-0.8, 1.8]}
  l_hip_pitch: {id: 12, servo: XM430-W350, range: [-1.8, 0.8]}
  r_knee: {id: 13, servo: XM430-W350, range: [-2.3, 0.0]}
  l_knee: {id: 14, servo: XM430-W350, range: [0.0, 2.3]}
  r_ank_pitch: {id: 15, servo: XM430-W350, range: [-1.3, 1.0]}
  l_ank_pitch: {id: 16, servo: XM430-W350, range: [-1.0, 1.3]}
  r_ank_roll: {id: 17, servo: XM430-W350, range: [-0.6, 0.6]}
  l_ank_roll: {id: 18, servo: XM430-W350, range: [-0.6, 0.6]}
  head_pan: {id: 19, servo: XM430-W350, range: [-1.57, 1.57]}
  head_tilt: {id: 20, servo: XM430-W350, range: [-0.8, 0.8]}

bus:
  port: /dev/ttyUSB0
  baudrate: 2000000
  protocol: 2.0
  latency_timer: 1
  return_delay: 0

control:
  rate_hz: 200
  nullspace_damping: 2.0
  sr_k0: 0.01
  sr_w0: 0.001
  # Standing with bent knees (hip -a, knee 2a, ankle -a in the sagittal plane, a = 0.4 rad) so the
  # soles stay flat; arms lowered to the sides with the elbows slightly bent.
  nominal_posture:
    l_hip_pitch: -0.4
    l_knee: 0.8
    l_ank_pitch: 0.4
    r_hip_pitch: 0.4
    r_knee: -0.8
    r_ank_pitch: -0.4
    l_sho_roll: 1.2
    r_sho_roll: -1.2
    l_el: -0.35
    r_el: 0.35
  start: {ramp_velocity: 0.5}
  stop: {action: rest, torque: off}

# Teleoperation with the arm as leader (`robotd run --config op3.yaml --leader
# open_manipulator_x.yaml`): the OP3 shares no joint with it, so the arm's tool leads: its
# displacement, at half size (the OP3's arm is about half the arm's length), moves the right hand.
leader: {track: r_hand, scale: 0.5}
