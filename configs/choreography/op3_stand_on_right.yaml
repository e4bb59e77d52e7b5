# OP3: shift the weight onto the right foot, lift the left foot 3 cm, hold it, put it back down
# and shift back: the contact schedule at work. The left foot's contact is released at 2.0 s
# (the support polygon becomes the right sole alone) and made again at 4.8 s, once the foot is
# back on the floor (the last 4 mm slowly, so it touches down without pushing into it). The
# foot's pose track keeps it level in the air.
name: op3_stand_on_right
hold: 1.0
tracks:
  shift:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [1.6, [0.008, -0.0475]]
      - [4.9, [0.008, -0.0475]]
      - [6.3, [0.0, 0.0]]
  left_foot:
    target: l_sole
    kind: pose
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [2.1, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
      - [2.8, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]]
      - [3.5, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]]
      - [4.1, [0.0, 0.0, 0.004, 0.0, 0.0, 0.0]]
      - [4.6, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
contacts:
  - {t: 2.0, contact: l_foot, active: false}
  - {t: 4.8, contact: l_foot, active: true}
