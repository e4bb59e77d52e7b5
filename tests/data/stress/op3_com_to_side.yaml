# Stress (OP3): the CoM thrown sideways to the outer edge of the left sole (8.65 cm) in 0.3 s,
# held, then thrown to the right edge in 0.3 s and held.
name: op3_com_to_side
hold: 1.5
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.0, 0.0865]]
      - [1.8, [0.0, 0.0865]]
      - [2.1, [0.0, -0.0865]]
