# Stress (human34): the CoM thrown to the toe edge of the soles in 0.3 s and held. At the start
# pose the CoM is 14.4 mm ahead of the sole frames and the soles' front edge 206.4 mm ahead:
# +0.192 m puts the target on the edge itself.
name: human34_com_to_toe
hold: 2.0
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.192, 0.0]]
