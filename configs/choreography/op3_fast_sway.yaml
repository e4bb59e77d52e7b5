# OP3: a fast trunk sway, the CoM thrown 3.5 cm left and right once a second, both feet down.
# Kinematically it is only a sideways CoM motion, but at this pace the ZMP runs ahead of the CoM
# (p = c − h c̈ / g): planned without the consistency check it leaves the soles by up to 23 mm,
# and in physics the robot rocks onto the outer edges of its feet and slides. The consistent
# motion keeps the ZMP `balance.zmp_margin` inside by taking a little less of the sway.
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
      - [0.25, [0.0, 0.035]]
      - [0.75, [0.0, -0.035]]
      - [1.25, [0.0, 0.035]]
      - [1.75, [0.0, -0.035]]
      - [2.25, [0.0, 0.0]]
