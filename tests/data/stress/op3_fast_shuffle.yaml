# Stress (OP3): fast shuffles. The weight goes onto the right foot in 0.5 s, the left foot is
# lifted 2 cm and put back (contact released at 0.7 s, made again at 1.6 s), then the weight
# goes over to the left foot in 0.6 s and the right foot is lifted and put back, then back to
# the middle: op3_stand_on_right's contact schedule at about three times its pace, both sides.
name: op3_fast_shuffle
hold: 1.0
tracks:
  shift:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.5, [0.008, -0.0475]]
      - [1.6, [0.008, -0.0475]]
      - [2.2, [0.008, 0.0475]]
      - [3.3, [0.008, 0.0475]]
      - [3.8, [0.0, 0.0]]
  left_foot:
    target: l_sole
    kind: pose
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [0.75, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [1.0, [0.0, 0.0, 0.02, 0.0, 0.0, 0.0]]
      - [1.3, [0.0, 0.0, 0.003, 0.0, 0.0, 0.0]]
      - [1.5, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
  right_foot:
    target: r_sole
    kind: pose
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [2.45, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [2.7, [0.0, 0.0, 0.02, 0.0, 0.0, 0.0]]
      - [3.0, [0.0, 0.0, 0.003, 0.0, 0.0, 0.0]]
      - [3.2, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
contacts:
  - {t: 0.7, contact: l_foot, active: false}
  - {t: 1.6, contact: l_foot, active: true}
  - {t: 2.4, contact: r_foot, active: false}
  - {t: 3.3, contact: r_foot, active: true}
