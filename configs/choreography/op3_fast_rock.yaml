# OP3: a fast rock onto the toes and back onto the heels, the CoM thrown 3.5 cm forward and
# back with a 1.2 s period, both feet down. Planned without the consistency check the ZMP
# leaves the soles by up to 21 mm at each turn and in physics the robot falls over its toes or
# heels; the consistent motion keeps the ZMP on the soles (the capture point steered back in)
# and stands.
name: op3_fast_rock
hold: 1.0
tracks:
  rock:
    kind: com_xy
    weight: 3.0
    values: relative
    interpolation: spline
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.035, 0.0]]
      - [0.9, [-0.035, 0.0]]
      - [1.5, [0.035, 0.0]]
      - [2.1, [-0.035, 0.0]]
      - [2.7, [0.0, 0.0]]
