# Poppy Humanoid — 25 Dynamixel servos on Protocol 1.0 at 1 Mbit/s, two buses (two USB2AX).
#
# Kinematics and inertias: the figures of the Poppy Humanoid URDF (poppy-project/poppy-humanoid,
# hardware/URDF/robots/Poppy_Humanoid.URDF, © the Poppy project, www.poppy-project.org, licensed
# CC BY-SA 4.0; this tree is an adaptation under the same licence), written out as an inline tree:
# joint origins, axes and limits, link masses, CoMs and inertias (<inertial>) are that file's
# numbers, rounded to 8 (lengths, angles) and 6 (masses, inertias) significant digits. Total mass
# 2.607 kg (the file's extra, non-standard per-link <mass> tags, 2.868 kg in all, are ignored
# as URDF parsers ignore them). No file is copied: the test suite checks this tree against the
# URDF in robotd/data/robots/poppy_humanoid/urdf/poppy_humanoid.urdf (mass, feet, hands and CoM at
# random poses).
#
# What is changed, and why:
# - The root. The URDF's pelvis frame has x = the robot's left and y = backward; robotd's world
#   (choreographies, balance, the base's pitch and yaw) is x forward, y left, z up. The tree
#   starts at a massless `base_link` in those axes, the pelvis on a fixed joint turned 90° about z.
#   Every link frame below it is the URDF's.
# - The left knee. In the URDF both knees turn about the same axis (0 0 -1 after the same origin
#   rpy), but their limits are mirrored: the right knee's [-2.339, 0.061] bends it, the left knee's
#   [-0.061, 2.339] only hyperextends it (positive angles swing the shin forward). Its axis is
#   mirrored here, (0 0 1), so it bends through its limits as the right knee does (positive = bent).
#   The other left/right pairs were compared the same way (mirrored axes with negated limits, or
#   the same axis with the same limits): they agree except r/l_shoulder_x, whose limits are
#   [-110°, 105°] and [-105°, 110°] about the same axis — the same kind of mismatch, but the range
#   is nearly symmetric (5°) and the configured ranges below are well inside either; and r/l_hip_y,
#   mirrored to 1° ([-85°, 105°] against [-104°, 84°]).
#
# Servos (from Poppy's own software configuration, poppy_humanoid.json, as we know it): MX-28AT
# everywhere except the hips' pitch (l/r_hip_y, ids 13/23) and the abdomen's pitch and roll
# (abs_y 31, abs_x 32), which are MX-64AT, and the head (head_z 36, head_y 37), AX-12A. Ids
# 11–15 left leg, 21–25 right leg, 31–35 torso, 36–37 head, 41–44 left arm, 51–54 right arm.
# Unsure: that set of MX-64 is as we remember Poppy's file (`robotd scan --config` on the robot
# names any id whose model differs); and `direction`/`offset`, which are all +1/0 here. Poppy's pypot configuration gives each motor an
# orientation and offset (e.g. ±90° on the shoulders, 20° on head_y) that map *its* angle
# convention, not this URDF's, so they cannot be taken over blindly: check each joint on the
# robot (torque off, move it by hand, compare `robotctl status` with the angle named here)
# before the first `run`.
#
# Buses: the real robot has two USB2AX adapters (CDC-ACM devices, so /dev/ttyACM*, no FTDI latency
# timer): the legs on one, the torso, head and arms on the other. Which is ttyACM0 depends on the
# order they enumerate; use /dev/serial/by-id/… paths on the robot.
#
# Joint ranges: the URDF's limits are the servos' travel; these are narrower to keep the frame
# clear of itself, deliberately conservative (widen them only after checking on the robot):
# knees bend one way only and never hyperextend; the feet are only 4.3 cm apart, so hip roll
# inward (adduction) and hip yaw toes-in are small; elbows stop short of the forearm meeting the
# upper arm; the arms hang at shoulder_x = π/2. Checked against the URDF's collision meshes:
# each joint moved alone to either bound, the others at the nominal posture, leaves every pair of
# links that are not neighbours apart (the nearest bounds are 0.03–0.08 rad short of a contact:
# hip roll inward, hip yaw outward, trunk pitch and roll, head_y, shoulder_x, arm_z). Motions that
# combine joints can still bring parts together (e.g. the hanging arms and a trunk leaning sideways).
#
# Servo gains: the legs' MX servos run at P gain 64, twice the factory 32 (see `joints`).
name: poppy_humanoid

model:
  fixed_base: false
  links:
    # Root: a massless base frame with robotd's axes (x forward, y left, z up); the URDF's
    # pelvis frame has x = robot's left and y = backward, so it hangs on a fixed joint
    # turned 90° about z.
    - {name: base_link, mass: 0}
    - name: pelvis
      parent: base_link
      joint: {name: base_to_pelvis, type: fixed, rpy: [0, 0, 1.57079633]}
      mass: 0.1852
      com: [-0.00013493246, -0.00039908626, 0.0019555693]
      inertia: [0.000101804, 3.56589e-08, -1.38613e-05, 0.000142404, -3.50683e-06, 9.38193e-05]
    - name: r_hip
      parent: pelvis
      joint: {name: r_hip_x, type: revolute, axis: [0, 0, -1], xyz: [-0.022541739, 0, 0],
              rpy: [1.5707963, 0, 0], limit: [-0.49741884, 0.52359878], max_velocity: 7, max_effort: 3.1}
      mass: 0.0843835
      com: [-0.041931061, 0.019056512, -0.004936916]
      inertia: [2.80785e-05, -1.23046e-06, 6.62396e-07, 2.83384e-05, -1.44609e-06, 2.15932e-05]
    - name: r_hip_motor
      parent: r_hip
      joint: {name: r_hip_z, type: revolute, axis: [0, -1, 0], xyz: [-0.043998611, 0, 0.005],
              rpy: [0, 0, 0], limit: [-1.5707963, 0.43633231], max_velocity: 7, max_effort: 3.1}
      mass: 0.0831708
      com: [0.00012677212, -0.022889611, -0.013498895]
      inertia: [2.94088e-05, -1.19905e-08, -2.40264e-07, 3.59802e-05, 7.97558e-07, 2.29201e-05]
    - name: r_thigh
      parent: r_hip_motor
      joint: {name: r_hip_y, type: revolute, axis: [-1, 0, 0], xyz: [0, -0.024, 0],
              rpy: [0, 0, 0], limit: [-1.4835299, 1.8325957], max_velocity: 8.2, max_effort: 7.3}
      mass: 0.116386
      com: [0.019250121, -0.14097417, 0.00043276526]
      inertia: [0.000357762, -4.71321e-05, 2.18885e-06, 5.1462e-05, -5.54069e-06, 0.000370172]
    - name: r_shin
      parent: r_thigh
      joint: {name: r_knee_y, type: revolute, axis: [0, 0, -1], xyz: [0, -0.182, 0],
              rpy: [0, 1.5707963, 0], limit: [-2.3387412, 0.061086524], max_velocity: 7, max_effort: 3.1}
      mass: 0.115582
      com: [-0.0015080939, -0.13704158, 0.022898859]
      inertia: [0.000397225, -1.73263e-05, 1.32921e-08, 3.98087e-05, -5.89722e-07, 0.000393658]
    - name: r_foot
      parent: r_shin
      joint: {name: r_ankle_y, type: revolute, axis: [-1, 0, 0], xyz: [0, -0.18, 0],
              rpy: [0, -1.5708, 0], limit: [-0.78539816, 0.78539816], max_velocity: 7, max_effort: 3.1}
      mass: 0.046788
      com: [0.02042933, -0.023335905, 0.026852607]
      inertia: [8.14404e-05, 1.79181e-07, -2.42059e-06, 8.86483e-05, -3.23019e-06, 1.79464e-05]
    - name: l_hip
      parent: pelvis
      joint: {name: l_hip_x, type: revolute, axis: [0, 0, -1], xyz: [0.022541739, 0, 0],
              rpy: [1.5707963, 0, 0], limit: [-0.52359878, 0.49741884], max_velocity: 7, max_effort: 3.1}
      mass: 0.0843843
      com: [0.041930647, 0.019056389, -0.0049369908]
      inertia: [2.80793e-05, 1.23086e-06, -6.62398e-07, 2.83406e-05, -1.446e-06, 2.15947e-05]
    - name: l_hip_motor
      parent: l_hip
      joint: {name: l_hip_z, type: revolute, axis: [0, -1, 0], xyz: [0.043998611, 0, 0.005],
              rpy: [0, 0, 0], limit: [-0.43633231, 1.5707963], max_velocity: 7, max_effort: 3.1}
      mass: 0.0831708
      com: [-0.00012707959, -0.02288961, -0.013498895]
      inertia: [2.94088e-05, 1.14532e-08, 2.40221e-07, 3.59802e-05, 7.97561e-07, 2.29201e-05]
    - name: l_thigh
      parent: l_hip_motor
      joint: {name: l_hip_y, type: revolute, axis: [1, 0, 0], xyz: [0, -0.024, 0],
              rpy: [0, 0, 0], limit: [-1.8151424, 1.4660766], max_velocity: 8.2, max_effort: 7.3}
      mass: 0.114854
      com: [-0.01925246, -0.14223093, 0.00061232316]
      inertia: [0.000344974, 4.73949e-05, -2.20113e-06, 5.11655e-05, -3.39115e-06, 0.000357718]
    - name: l_shin
      parent: l_thigh
      joint: {name: l_knee_y, type: revolute, axis: [0, 0, 1], xyz: [0, -0.182, 0],
              rpy: [0, 1.5707963, 0], limit: [-0.061086524, 2.3387412], max_velocity: 7, max_effort: 3.1}  # CORRECTED: the URDF's axis [0, 0, -1] (mirrored against the limits)
      mass: 0.115582
      com: [-0.0015080915, -0.13704158, -0.022903358]
      inertia: [0.000397225, -1.73263e-05, -3.52147e-09, 3.98086e-05, 5.50111e-07, 0.000393658]
    - name: l_foot
      parent: l_shin
      joint: {name: l_ankle_y, type: revolute, axis: [1, 0, 0], xyz: [0, -0.18, 0],
              rpy: [0, -1.5708, 0], limit: [-0.78539816, 0.78539816], max_velocity: 7, max_effort: 3.1}
      mass: 0.0468257
      com: [-0.0204278, -0.023322293, 0.026833276]
      inertia: [8.14635e-05, -1.79216e-07, 2.42595e-06, 8.86587e-05, -3.23538e-06, 1.79638e-05]
    - name: abs_motors
      parent: pelvis
      joint: {name: abs_y, type: revolute, axis: [-1, 0, 0], xyz: [0, -0.017, 0.061],
              rpy: [1.5707963, 0, 0], limit: [-0.87266463, 0.20943951], max_velocity: 8.2, max_effort: 7.3}
      mass: 0.167667
      com: [-6.2977949e-05, 0.01335914, -0.019568763]
      inertia: [0.000151721, -2.41666e-07, -2.06689e-07, 0.000131382, -2.13905e-06, 6.52732e-05]
    - name: abdomen
      parent: abs_motors
      joint: {name: abs_x, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0],
              rpy: [0, 0, 0], limit: [-0.78539816, 0.78539816], max_velocity: 8.2, max_effort: 7.3}
      mass: 0.038411
      com: [4.7035864e-07, 0.044531426, -0.022296045]
      inertia: [5.93652e-05, -8.25772e-11, -2.55037e-10, 5.98641e-05, 3.94818e-07, 2.35988e-05]
    - name: spine
      parent: abdomen
      joint: {name: abs_z, type: revolute, axis: [0, 1, 0], xyz: [0, 0.051637474, 0],
              rpy: [0, 0, 0], limit: [-1.5707963, 1.5707963], max_velocity: 7, max_effort: 3.1}
      mass: 0.0926815
      com: [-2.4041189e-07, 0.028845167, -0.010097512]
      inertia: [3.84764e-05, -1.20593e-09, -2.38589e-10, 2.73205e-05, 1.4749e-06, 3.26595e-05]
    - name: bust_motors
      parent: spine
      joint: {name: bust_y, type: revolute, axis: [-1, 0, 0], xyz: [0, 0.07985, 0.0028],
              rpy: [0, 0, 0], limit: [-1.1693706, 0.4712389], max_velocity: 7, max_effort: 3.1}
      mass: 0.158876
      com: [3.5087242e-05, 0.010522029, -0.017433145]
      inertia: [0.000100954, -3.89105e-07, 9.7175e-08, 8.94288e-05, -1.31738e-06, 4.26226e-05]
    - name: chest
      parent: bust_motors
      joint: {name: bust_x, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0],
              rpy: [0, 0, 0], limit: [-0.6981317, 0.6981317], max_velocity: 7, max_effort: 3.1}
      mass: 0.262926
      com: [2.3525646e-06, 0.051494818, -0.010546306]
      inertia: [0.000154597, 2.32304e-08, -2.4714e-08, 0.000750953, 1.5353e-06, 0.00068855]
    - name: neck
      parent: chest
      joint: {name: head_z, type: revolute, axis: [0, 1, 0], xyz: [0, 0.084, 0.005],
              rpy: [0, 0, 0], limit: [-1.5707963, 1.5707963], max_velocity: 10, max_effort: 1.8}
      mass: 0.00588497
      com: [-0.0014748636, 0.0092845526, 2.8960075e-06]
      inertia: [7.25597e-07, -9.29944e-08, 2.01438e-10, 2.33536e-06, 1.55384e-11, 2.57395e-06]
    - name: head
      parent: neck
      joint: {name: head_y, type: revolute, axis: [-1, 0, 0], xyz: [0, 0.02, 0],
              rpy: [-0.34906585, 0, 0], limit: [-0.78539816, 0.10471976], max_velocity: 10, max_effort: 1.8}
      mass: 0.188564
      com: [0.00055754417, 0.032743769, -0.013254578]
      inertia: [0.00035333, -2.17595e-07, 4.10679e-06, 0.000384587, -2.16656e-05, 0.000396626]
    - name: l_shoulder
      parent: chest
      joint: {name: l_shoulder_y, type: revolute, axis: [1, 0, 0], xyz: [0.0771, 0.05, 0.004],
              rpy: [-1.5707963, 0, 0], limit: [-2.0943951, 2.7052603], max_velocity: 7, max_effort: 3.1}
      mass: 0.00843599
      com: [0.010524649, 0.0017980532, -0.0091520199]
      inertia: [3.39607e-06, -4.79546e-08, 2.95435e-08, 3.56726e-06, 1.00382e-08, 1.84635e-06]
    - name: l_shoulder_motor
      parent: l_shoulder
      joint: {name: l_shoulder_x, type: revolute, axis: [0, 0, 1], xyz: [0.0284, 0, 0],
              rpy: [3.1415927, 0, 1.5707963], limit: [-1.8325957, 1.9198622], max_velocity: 7, max_effort: 3.1}
      mass: 0.0828144
      com: [2.2556224e-07, 0.012575674, 0.0085982604]
      inertia: [2.76486e-05, 1.32208e-10, 6.68898e-10, 1.64428e-05, 7.23402e-07, 2.26416e-05]
    - name: l_upper_arm
      parent: l_shoulder_motor
      joint: {name: l_arm_z, type: revolute, axis: [0, 1, 0], xyz: [0, 0.03625, 0.0185],
              rpy: [0, 0, 0], limit: [-1.8325957, 1.8325957], max_velocity: 7, max_effort: 3.1}
      mass: 0.168141
      com: [3.3051873e-05, 0.062825624, -0.010637604]
      inertia: [0.000280828, 6.03219e-07, 3.24531e-09, 4.23294e-05, 3.11053e-06, 0.000275916]
    - name: l_forearm
      parent: l_upper_arm
      joint: {name: l_elbow_y, type: revolute, axis: [1, 0, 0], xyz: [0, 0.11175, -0.01],
              rpy: [0, 0, 0], limit: [-2.5830873, 0.017453293], max_velocity: 7, max_effort: 3.1}
      mass: 0.0486512
      com: [0.0069148002, 0.10715759, 0.0049902147]
      inertia: [0.000185804, 7.31763e-06, -9.00807e-08, 1.51053e-05, -1.35878e-05, 0.000182746]
    - name: r_shoulder
      parent: chest
      joint: {name: r_shoulder_y, type: revolute, axis: [-1, 0, 0], xyz: [-0.0771, 0.05, 0.004],
              rpy: [-1.5707963, 0, 0], limit: [-2.7052603, 2.0943951], max_velocity: 7, max_effort: 3.1}
      mass: 0.0084819
      com: [-0.010497028, 0.0017261107, -0.0091661007]
      inertia: [3.40574e-06, 4.4854e-08, -3.01047e-08, 3.57001e-06, 1.1602e-08, 1.85572e-06]
    - name: r_shoulder_motor
      parent: r_shoulder
      joint: {name: r_shoulder_x, type: revolute, axis: [0, 0, -1], xyz: [-0.0284, 0, 0],
              rpy: [3.1415927, 0, -1.5707963], limit: [-1.9198622, 1.8325957], max_velocity: 7, max_effort: 3.1}
      mass: 0.0828144
      com: [2.2556224e-07, 0.012575674, 0.0085982604]
      inertia: [2.76486e-05, 1.32208e-10, 6.68898e-10, 1.64428e-05, 7.23402e-07, 2.26416e-05]
    - name: r_upper_arm
      parent: r_shoulder_motor
      joint: {name: r_arm_z, type: revolute, axis: [0, 1, 0], xyz: [0, 0.03625, 0.0185],
              rpy: [0, 0, 0], limit: [-1.8325957, 1.8325957], max_velocity: 7, max_effort: 3.1}
      mass: 0.168141
      com: [-3.3254871e-05, 0.062825624, -0.010637603]
      inertia: [0.000280828, -6.03128e-07, -3.86325e-09, 4.23293e-05, 3.11054e-06, 0.000275916]
    - name: r_forearm
      parent: r_upper_arm
      joint: {name: r_elbow_y, type: revolute, axis: [-1, 0, 0], xyz: [0, 0.11175, -0.01],
              rpy: [0, 0, 0], limit: [-0.017453293, 2.5830873], max_velocity: 7, max_effort: 3.1}
      mass: 0.0486511
      com: [-0.0069161859, 0.10715791, 0.0049898398]
      inertia: [0.000185805, -7.32255e-06, 9.10153e-08, 1.5106e-05, -1.35866e-05, 0.000182749]

frames:
  # Sole frames: the foot links have y up and z forward; rpy [-π/2, -π/2, 0] turns the frame so
  # its x is forward, y left and z the sole normal, up. Origin: centre of the bottom face of the
  # foot mesh's outline (the flat face at foot y = -0.035 m).
  l_sole: {parent: l_foot, xyz: [-0.0189, -0.035, 0.0285], rpy: [-1.5707963, -1.5707963, 0]}
  r_sole: {parent: r_foot, xyz: [0.02, -0.035, 0.0272], rpy: [-1.5707963, -1.5707963, 0]}
  # Hand frames at the tip of the forearm (Poppy's hand is the end of the forearm part; the
  # forearm runs along its link's y axis).
  l_hand: {parent: l_forearm, xyz: [0, 0.2134, 0]}
  r_hand: {parent: r_forearm, xyz: [0, 0.2134, 0]}
  torso: {parent: chest, xyz: [0, 0, 0]}
  # (the head is the link `head`)

contacts:
  # Sole polygon: an octagon inside the outline of the foot mesh's bottom face (14.5 × 5.2 cm,
  # rounded at toe and heel), corners in the sole frame (x forward, y left).
  l_foot:
    frame: l_sole
    polygon: [[-0.06, -0.0247], [0.0448, -0.0259], [0.072, -0.0106], [0.0683, 0.0121],
              [0.022, 0.0259], [-0.0292, 0.0219], [-0.0635, 0.012], [-0.0726, -0.002]]
    mu: 0.7
    active: true
  r_foot:
    frame: r_sole
    polygon: [[-0.0605, 0.0236], [-0.0722, 0.0011], [-0.0447, -0.0201], [0.0076, -0.0246],
              [0.0619, -0.0201], [0.0718, -0.0088], [0.0722, 0.0138], [0.0471, 0.0246]]
    mu: 0.7
    active: true

buses:
  legs: {port: /dev/ttyACM0, baudrate: 1000000, protocol: 1.0}
  upper: {port: /dev/ttyACM1, baudrate: 1000000, protocol: 1.0}

# Servo gains. Position servos are springs: the MX-28's factory P gain of 32 holds 6.4 N·m/rad
# (robotd's servo model), so the two ankles give 12.7 N·m/rad against the m·g·h ≈ 12 N·m/rad that
# tips a 2.6 kg figure with its CoM 0.46 m up: it stands only with the knees and hips perfectly
# still. In simulation (`robotd simulate`, this config) poppy_reach falls with the legs at P 32,
# 36 and 40 and stands from P 44; P 64 on every leg servo (10 × MX, twice the factory gain, the
# ankles 25.5 N·m/rad) gives 45 % margin over that; poppy_punch stands from P 56 to at least 96.
# The torso, arms and head keep their factory gains (a stiffer servo oscillates and heats more,
# and they carry little of the standing load). On the robot, raise P only as far as it stays
# free of buzzing, and watch the servos' temperature. On one foot P 64 is not enough: the stance
# ankle and knee give way under gravity (`robotd check`: 4.2 N·m/rad too soft; they hold from
# about P 86), so `robotd retarget` does a person's steps with both feet down.
joints:
  l_hip_x: {id: 11, servo: MX-28(1.0), bus: legs, range: [-0.4, 0.06], gains: {p: 64}}  # roll: + inward (the feet are 4.3 cm apart)
  l_hip_z: {id: 12, servo: MX-28(1.0), bus: legs, range: [-0.25, 0.15], gains: {p: 64}}  # yaw: + toes in
  l_hip_y: {id: 13, servo: MX-64(1.0), bus: legs, range: [-1.4, 0.4], gains: {p: 64}}  # pitch: - forward (flexion)
  l_knee_y: {id: 14, servo: MX-28(1.0), bus: legs, range: [0.0, 2.0], gains: {p: 64}}  # + bends (axis corrected, see above)
  l_ankle_y: {id: 15, servo: MX-28(1.0), bus: legs, range: [-0.6, 0.6], gains: {p: 64}}  # + toes down
  r_hip_x: {id: 21, servo: MX-28(1.0), bus: legs, range: [-0.06, 0.4], gains: {p: 64}}  # roll: - inward
  r_hip_z: {id: 22, servo: MX-28(1.0), bus: legs, range: [-0.15, 0.25], gains: {p: 64}}  # yaw: - toes in
  r_hip_y: {id: 23, servo: MX-64(1.0), bus: legs, range: [-0.4, 1.4], gains: {p: 64}}  # pitch: + forward (flexion)
  r_knee_y: {id: 24, servo: MX-28(1.0), bus: legs, range: [-2.0, 0.0], gains: {p: 64}}  # - bends
  r_ankle_y: {id: 25, servo: MX-28(1.0), bus: legs, range: [-0.6, 0.6], gains: {p: 64}}  # - toes down
  abs_y: {id: 31, servo: MX-64(1.0), bus: upper, range: [-0.5, 0.15]}  # - leans forward
  abs_x: {id: 32, servo: MX-64(1.0), bus: upper, range: [-0.28, 0.28]}
  abs_z: {id: 33, servo: MX-28(1.0), bus: upper, range: [-0.8, 0.8]}
  bust_y: {id: 34, servo: MX-28(1.0), bus: upper, range: [-0.5, 0.3]}  # - leans forward
  bust_x: {id: 35, servo: MX-28(1.0), bus: upper, range: [-0.15, 0.15]}
  head_z: {id: 36, servo: AX-12A, bus: upper, range: [-1.2, 1.2]}
  head_y: {id: 37, servo: AX-12A, bus: upper, range: [-0.6, 0.05]}  # - looks down
  l_shoulder_y: {id: 41, servo: MX-28(1.0), bus: upper, range: [-1.0, 2.3]}  # π/2 hanging; less swings it forward
  l_shoulder_x: {id: 42, servo: MX-28(1.0), bus: upper, range: [-0.3, 1.55]}  # π/2 hanging; less raises it sideways
  l_arm_z: {id: 43, servo: MX-28(1.0), bus: upper, range: [-0.9, 0.9]}
  l_elbow_y: {id: 44, servo: MX-28(1.0), bus: upper, range: [-2.0, 0.0]}  # - bends
  r_shoulder_y: {id: 51, servo: MX-28(1.0), bus: upper, range: [-2.3, 1.0]}  # -π/2 hanging; more swings it forward
  r_shoulder_x: {id: 52, servo: MX-28(1.0), bus: upper, range: [-0.3, 1.55]}  # π/2 hanging; less raises it sideways
  r_arm_z: {id: 53, servo: MX-28(1.0), bus: upper, range: [-0.9, 0.9]}
  r_elbow_y: {id: 54, servo: MX-28(1.0), bus: upper, range: [0.0, 2.0]}  # + bends

control:
  # 100 Hz: on Protocol 1.0 every bus exchange costs at least one USB frame (1 ms on the USB2AX),
  # and a tick on the upper bus is a goal write, a Bulk Read of its 13 MX and two reads of the AX-12A
  # (which have no Bulk Read); the daemon says at start-up what each bus holds.
  rate_hz: 100
  nullspace_damping: 2.0
  sr_k0: 0.01
  sr_w0: 0.001
  # Standing with slightly bent knees (hip -a, knee 2a, ankle -a in the sagittal plane,
  # a = 0.25 rad; signs per joint from the axes above) so the soles stay flat, arms hanging at the
  # sides (shoulder_x π/2 is straight down from the URDF's T-pose) a little out and the elbows
  # a little bent.
  nominal_posture:
    l_hip_y: -0.25
    l_knee_y: 0.5
    l_ankle_y: -0.25
    r_hip_y: 0.25
    r_knee_y: -0.5
    r_ankle_y: 0.25
    l_shoulder_y: 1.5708
    r_shoulder_y: -1.5708
    l_shoulder_x: 1.4
    r_shoulder_x: 1.4
    l_elbow_y: -0.3
    r_elbow_y: 0.3
  start: {ramp_velocity: 0.5}
  stop: {action: rest, torque: off}

