# OP3: sway the trunk left and right over the feet (CoM moved sideways, both feet down).
name: op3_sway
hold: 1.0
tracks:
  sway:
    kind: com_xy
    weight: 3.0
    values: relative
    interpolation: spline
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [1.0, [0.0, 0.03]]
      - [2.0, [0.0, -0.03]]
      - [3.0, [0.0, 0.03]]
      - [4.0, [0.0, 0.0]]
