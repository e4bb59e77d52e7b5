# human34 — the 34-DoF human figure of the paper's Fig. 1: 6 base DoF + 28 joints.
#
# Joint split (28): legs 2 × 6 (hip yaw/roll/pitch, knee, ankle pitch/roll), arms 2 × 5 (shoulder
# pitch/roll/yaw, elbow, wrist pitch), waist 3 (yaw/roll/pitch), neck 3 (yaw/roll/pitch).
#
# Segment parameters: de Leva P. (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
# parameters", J. Biomechanics 29(9):1223–1230, Table 4, male values, for de Leva's reference
# subject (stature 1.741 m, mass 73.0 kg): segment lengths, masses (% body mass), CoM positions
# (% of length from the first endpoint) and radii of gyration (% of length; sagittal → link x,
# transverse → y, longitudinal → z, for the foot longitudinal → x and sagittal → z).
#   segment        endpoints   length  mass%   CoM%   r_sag  r_trans r_long
#   head+neck      VERT–CERV   242.9    6.94  50.02   30.3   31.5   26.1
#   upper trunk    CERV–XYPH   242.1   15.96  50.66   50.5   32.0   46.5
#   middle trunk   XYPH–OMPH   215.5   16.33  45.02   48.2   38.3   46.8
#   lower trunk    OMPH–MIDH   145.7   11.17  61.15   61.5   55.1   58.7
#   upper arm      SJC–EJC     281.7    2.71  57.72   28.5   26.9   15.8
#   forearm        EJC–WJC     268.9    1.62  45.74   27.6   26.5   12.1
#   hand           WJC–MET3     86.2    0.61  79.00   62.8   51.3   40.1
#   thigh          HJC–KJC     422.2   14.16  40.95   32.9   32.9   14.9
#   shank          KJC–LMAL    434.0    4.33  44.59   25.5   24.9   10.3
#   foot           HEEL–TTIP   258.1    1.37  44.15   25.7   24.5   12.4
# Not in the table (chosen here): hip joint centres 0.085 m either side of MIDH, shoulder joint
# centres 0.18 m either side and 0.10 m below CERV, ankle 0.068 m above the sole, heel 0.05 m
# behind the ankle, foot 0.10 m wide. Segments are stacked vertically, so the figure stands
# 1.77 m (the table's mean lengths do not add up to the mean stature).
# Multi-DoF joints are chains of revolute joints with massless intermediate links.
#
# Servos are virtual (XM430-W350, ids 1–28) so that the figure can be streamed to a mock bus.
# Axes: x forward, y left, z up. Sign conventions: hip/knee/ankle/elbow pitch positive about +y
# (knee flexion positive, hip and elbow flexion negative); roll positive about +x (left
# abduction positive); yaw positive about +z.
name: human34

model:
  fixed_base: false
  links:
    # lower trunk (LPT, OMPH–MIDH); frame at the mid-hip point MIDH
    - name: pelvis
      mass: 8.1541
      com: [0, 0, 0.0566045]
      inertia: [0.0654705, 0, 0, 0.0525531, 0, 0.0596446]
    # waist: 3 DoF at the omphalion (OMPH); massless intermediate links
    - name: waist_yaw_link
      parent: pelvis
      joint: {name: waist_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0.1457]}
    - name: waist_roll_link
      parent: waist_yaw_link
      joint: {name: waist_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    # torso = middle + upper trunk (MPT XYPH–OMPH + UPT CERV–XYPH), combined by the parallel-axis theorem
    - name: torso
      parent: waist_roll_link
      joint: {name: waist_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, 0]}
      mass: 23.5717
      com: [0, 0, 0.225477]
      inertia: [0.578871, 0, 0, 0.427238, 0, 0.26891]
    # neck: 3 DoF at the cervicale (CERV)
    - name: neck_yaw_link
      parent: torso
      joint: {name: neck_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0.4576]}
    - name: neck_roll_link
      parent: neck_yaw_link
      joint: {name: neck_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    # head + neck (VERT–CERV)
    - name: head
      parent: neck_roll_link
      joint: {name: neck_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, 0]}
      mass: 5.0662
      com: [0, 0, 0.121401]
      inertia: [0.0274424, 0, 0, 0.0296591, 0, 0.0203619]
    # left arm: shoulder 3 DoF at the shoulder joint centre SJC, elbow, wrist
    - name: l_shoulder_pitch_link
      parent: torso
      joint: {name: l_sho_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0.18, 0.3576]}
    - name: l_shoulder_roll_link
      parent: l_shoulder_pitch_link
      joint: {name: l_sho_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    - name: l_upper_arm
      parent: l_shoulder_roll_link
      joint: {name: l_sho_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0]}
      mass: 1.9783
      com: [0, 0, -0.162597]
      inertia: [0.0127513, 0, 0, 0.0113598, 0, 0.00391904]
    - name: l_forearm
      parent: l_upper_arm
      joint: {name: l_elbow, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.2817]}
      mass: 1.1826
      com: [0, 0, -0.122995]
      inertia: [0.00651385, 0, 0, 0.00600498, 0, 0.00125196]
    - name: l_hand_link
      parent: l_forearm
      joint: {name: l_wrist_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.2689]}
      mass: 0.4453
      com: [0, 0, -0.068098]
      inertia: [0.00130493, 0, 0, 0.000870767, 0, 0.000532054]
    # right arm: shoulder 3 DoF at the shoulder joint centre SJC, elbow, wrist
    - name: r_shoulder_pitch_link
      parent: torso
      joint: {name: r_sho_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, -0.18, 0.3576]}
    - name: r_shoulder_roll_link
      parent: r_shoulder_pitch_link
      joint: {name: r_sho_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    - name: r_upper_arm
      parent: r_shoulder_roll_link
      joint: {name: r_sho_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, 0, 0]}
      mass: 1.9783
      com: [0, 0, -0.162597]
      inertia: [0.0127513, 0, 0, 0.0113598, 0, 0.00391904]
    - name: r_forearm
      parent: r_upper_arm
      joint: {name: r_elbow, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.2817]}
      mass: 1.1826
      com: [0, 0, -0.122995]
      inertia: [0.00651385, 0, 0, 0.00600498, 0, 0.00125196]
    - name: r_hand_link
      parent: r_forearm
      joint: {name: r_wrist_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.2689]}
      mass: 0.4453
      com: [0, 0, -0.068098]
      inertia: [0.00130493, 0, 0, 0.000870767, 0, 0.000532054]
    # left leg: hip 3 DoF at the hip joint centre HJC, knee, ankle 2 DoF
    - name: l_hip_yaw_link
      parent: pelvis
      joint: {name: l_hip_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, 0.085, 0]}
    - name: l_hip_roll_link
      parent: l_hip_yaw_link
      joint: {name: l_hip_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    - name: l_thigh
      parent: l_hip_roll_link
      joint: {name: l_hip_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, 0]}
      mass: 10.3368
      com: [0, 0, -0.172891]
      inertia: [0.199441, 0, 0, 0.199441, 0, 0.0409068]
    - name: l_shank
      parent: l_thigh
      joint: {name: l_knee, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.4222]}
      mass: 3.1609
      com: [0, 0, -0.193521]
      inertia: [0.0387142, 0, 0, 0.0369138, 0, 0.00631633]
    - name: l_ankle_pitch_link
      parent: l_shank
      joint: {name: l_ankle_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.434]}
    - name: l_foot
      parent: l_ankle_pitch_link
      joint: {name: l_ankle_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
      mass: 1.0001
      com: [0.0639511, 0, -0.034]
      inertia: [0.00102438, 0, 0, 0.003999, 0, 0.00440033]
    # right leg: hip 3 DoF at the hip joint centre HJC, knee, ankle 2 DoF
    - name: r_hip_yaw_link
      parent: pelvis
      joint: {name: r_hip_yaw, type: revolute, axis: [0, 0, 1], xyz: [0, -0.085, 0]}
    - name: r_hip_roll_link
      parent: r_hip_yaw_link
      joint: {name: r_hip_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
    - name: r_thigh
      parent: r_hip_roll_link
      joint: {name: r_hip_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, 0]}
      mass: 10.3368
      com: [0, 0, -0.172891]
      inertia: [0.199441, 0, 0, 0.199441, 0, 0.0409068]
    - name: r_shank
      parent: r_thigh
      joint: {name: r_knee, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.4222]}
      mass: 3.1609
      com: [0, 0, -0.193521]
      inertia: [0.0387142, 0, 0, 0.0369138, 0, 0.00631633]
    - name: r_ankle_pitch_link
      parent: r_shank
      joint: {name: r_ankle_pitch, type: revolute, axis: [0, 1, 0], xyz: [0, 0, -0.434]}
    - name: r_foot
      parent: r_ankle_pitch_link
      joint: {name: r_ankle_roll, type: revolute, axis: [1, 0, 0], xyz: [0, 0, 0]}
      mass: 1.0001
      com: [0.0639511, 0, -0.034]
      inertia: [0.00102438, 0, 0, 0.003999, 0, 0.00440033]

frames:
  l_sole: {parent: l_foot, xyz: [0.0, 0.0, -0.068]}
  r_sole: {parent: r_foot, xyz: [0.0, 0.0, -0.068]}
  l_hand: {parent: l_hand_link, xyz: [0.0, 0.0, -0.0862]}   # MET3, the hand's end
  r_hand: {parent: r_hand_link, xyz: [0.0, 0.0, -0.0862]}
  head_top: {parent: head, xyz: [0.0, 0.0, 0.2429]}          # VERT

contacts:
  l_foot: {frame: l_sole, rectangle: {size: [0.2581, 0.10], center: [0.0791, 0.0]}, mu: 0.6}
  r_foot: {frame: r_sole, rectangle: {size: [0.2581, 0.10], center: [0.0791, 0.0]}, mu: 0.6}

joints:
  l_hip_yaw: {id: 1, servo: XM430-W350, range: [-0.7, 0.7]}
  l_hip_roll: {id: 2, servo: XM430-W350, range: [-0.4, 0.8]}
  l_hip_pitch: {id: 3, servo: XM430-W350, range: [-2.0, 0.5]}
  l_knee: {id: 4, servo: XM430-W350, range: [0.0, 2.3]}
  l_ankle_pitch: {id: 5, servo: XM430-W350, range: [-0.5, 0.8]}
  l_ankle_roll: {id: 6, servo: XM430-W350, range: [-0.4, 0.4]}
  r_hip_yaw: {id: 7, servo: XM430-W350, range: [-0.7, 0.7]}
  r_hip_roll: {id: 8, servo: XM430-W350, range: [-0.8, 0.4]}
  r_hip_pitch: {id: 9, servo: XM430-W350, range: [-2.0, 0.5]}
  r_knee: {id: 10, servo: XM430-W350, range: [0.0, 2.3]}
  r_ankle_pitch: {id: 11, servo: XM430-W350, range: [-0.5, 0.8]}
  r_ankle_roll: {id: 12, servo: XM430-W350, range: [-0.4, 0.4]}
  waist_yaw: {id: 13, servo: XM430-W350, range: [-0.6, 0.6]}
  waist_roll: {id: 14, servo: XM430-W350, range: [-0.4, 0.4]}
  waist_pitch: {id: 15, servo: XM430-W350, range: [-0.4, 1.2]}
  neck_yaw: {id: 16, servo: XM430-W350, range: [-1.2, 1.2]}
  neck_roll: {id: 17, servo: XM430-W350, range: [-0.6, 0.6]}
  neck_pitch: {id: 18, servo: XM430-W350, range: [-0.8, 1.0]}
  l_sho_pitch: {id: 19, servo: XM430-W350, range: [-3.0, 0.9]}
  l_sho_roll: {id: 20, servo: XM430-W350, range: [-0.3, 2.8]}
  l_sho_yaw: {id: 21, servo: XM430-W350, range: [-1.5, 1.5]}
  l_elbow: {id: 22, servo: XM430-W350, range: [-2.5, 0.0]}
  l_wrist_pitch: {id: 23, servo: XM430-W350, range: [-1.2, 1.2]}
  r_sho_pitch: {id: 24, servo: XM430-W350, range: [-3.0, 0.9]}
  r_sho_roll: {id: 25, servo: XM430-W350, range: [-2.8, 0.3]}
  r_sho_yaw: {id: 26, servo: XM430-W350, range: [-1.5, 1.5]}
  r_elbow: {id: 27, servo: XM430-W350, range: [-2.5, 0.0]}
  r_wrist_pitch: {id: 28, servo: XM430-W350, range: [-1.2, 1.2]}

bus:
  port: /dev/ttyUSB0
  baudrate: 3000000
  protocol: 2.0

control:
  rate_hz: 200
  # Relaxed standing: knees slightly bent with flat feet (hip -a, knee 2a, ankle -a, a = 0.15),
  # elbows slightly bent, arms slightly away from the body.
  nominal_posture:
    l_hip_pitch: -0.15
    l_knee: 0.3
    l_ankle_pitch: -0.15
    r_hip_pitch: -0.15
    r_knee: 0.3
    r_ankle_pitch: -0.15
    l_sho_roll: 0.1
    r_sho_roll: -0.1
    l_elbow: -0.3
    r_elbow: -0.3

# Physics: no Dynamixel could carry a 73 kg figure, so the simulation drives every joint with a
# human-scale position servo instead of the XM430's own figures (see README, "Physics"): stiff,
# and well damped in the legs and trunk, which carry the body; lightly damped in the arms and
# neck, which must move fast.
sim:
  actuator:
    kp: 8000          # N·m/rad
    torque: 1500      # N·m
    damping: 30       # N·m·s/rad
    armature: 0.05    # kg·m²
    frictionloss: 0.5 # N·m
  joints:
    l_hip_yaw: {damping: 400}
    l_hip_roll: {damping: 400}
    l_hip_pitch: {damping: 400}
    l_knee: {damping: 400}
    l_ankle_pitch: {damping: 400}
    l_ankle_roll: {damping: 400}
    r_hip_yaw: {damping: 400}
    r_hip_roll: {damping: 400}
    r_hip_pitch: {damping: 400}
    r_knee: {damping: 400}
    r_ankle_pitch: {damping: 400}
    r_ankle_roll: {damping: 400}
    waist_yaw: {damping: 400}
    waist_roll: {damping: 400}
    waist_pitch: {damping: 400}
