# human34: squat 12 cm and come back up, trunk upright, feet down.
name: human34_squat
hold: 1.0
tracks:
  pelvis:
    target: pelvis
    kind: pose
    values: relative          # [x, y, z, roll, pitch, yaw] offsets
    keyframes:
      - [0.0, [0, 0, 0.0, 0, 0, 0]]
      - [1.5, [0, 0, -0.12, 0, 0, 0]]
      - [3.0, [0, 0, 0.0, 0, 0, 0]]
