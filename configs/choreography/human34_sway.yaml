# human34: sway the trunk left and right over the feet (CoM moved 6 cm sideways, both feet down).
name: human34_sway
hold: 1.0
tracks:
  sway:
    kind: com_xy
    weight: 3.0
    values: relative
    interpolation: spline
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [1.0, [0.0, 0.06]]
      - [2.0, [0.0, -0.06]]
      - [3.0, [0.0, 0.06]]
      - [4.0, [0.0, 0.0]]
