# Stress (human34): fast shuffles. The weight goes onto the right foot (8.5 cm over) in 0.6 s,
# the left foot is lifted 3 cm and put back (contact released at 0.8 s, made again at 1.8 s),
# then the weight goes over to the left foot in 0.7 s and the right foot is lifted and put back,
# then back to the middle.
name: human34_fast_shuffle
hold: 1.0
tracks:
  shift:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.6, [0.04, -0.085]]
      - [1.8, [0.04, -0.085]]
      - [2.5, [0.04, 0.085]]
      - [3.7, [0.04, 0.085]]
      - [4.3, [0.0, 0.0]]
  left_foot:
    target: l_sole
    kind: pose
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [0.85, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [1.15, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]]
      - [1.5, [0.0, 0.0, 0.004, 0.0, 0.0, 0.0]]
      - [1.7, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
  right_foot:
    target: r_sole
    kind: pose
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [2.75, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [3.05, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]]
      - [3.4, [0.0, 0.0, 0.004, 0.0, 0.0, 0.0]]
      - [3.6, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
contacts:
  - {t: 0.8, contact: l_foot, active: false}
  - {t: 1.8, contact: l_foot, active: true}
  - {t: 2.7, contact: r_foot, active: false}
  - {t: 3.7, contact: r_foot, active: true}
