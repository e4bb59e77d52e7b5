# OP3: a fast trunk sway, the CoM thrown 2.5 cm left and right once a second, both feet down.
# Kinematically it is only a sideways CoM motion, but at this pace the ZMP runs ahead of the CoM
# (p = c − h c̈ / g) to within millimetres of the soles' outer edges. The servos lag and sag, so a
# plan that uses the polygon to its edge rocks the real robot over: the consistent motion keeps
# the ZMP `balance.zmp_margin` inside by taking a little less of the sway.
name: op3_fast_sway
hold: 1.0
tracks:
  sway:
    kind: com_xy
    weight: 3.0
    values: relative
    interpolation: spline
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.25, [0.0, 0.025]]
      - [0.75, [0.0, -0.025]]
      - [1.25, [0.0, 0.025]]
      - [1.75, [0.0, -0.025]]
      - [2.25, [0.0, 0.0]]
