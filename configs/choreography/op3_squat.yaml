# OP3: squat 4 cm and come back up, trunk upright, feet down.
name: op3_squat
hold: 1.0
tracks:
  pelvis:
    target: torso
    kind: pose
    values: relative          # [x, y, z, roll, pitch, yaw] offsets
    keyframes:
      - [0.0, [0, 0, 0.0, 0, 0, 0]]
      - [1.5, [0, 0, -0.04, 0, 0, 0]]
      - [3.0, [0, 0, 0.0, 0, 0, 0]]
