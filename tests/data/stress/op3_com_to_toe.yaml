# Stress (OP3): the CoM thrown to the toe edge of the soles in 0.3 s and held there. At the start
# pose the CoM is 7.6 mm behind the sole frames and the soles' front edge 63.6 mm ahead of them,
# so +0.071 m puts the target on the edge itself: the solver must stop the CoM short of it (the
# ZMP stays `zmp_margin` inside, the capture point is steered back) and the track gives way.
name: op3_com_to_toe
hold: 2.0
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.071, 0.0]]
