# OP3: both arms swung forward and up fast (0.3 s), held, and back down, feet down.
name: op3_arm_swing
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.3, [0.08, 0.0, 0.08]]
      - [0.6, [0.08, 0.0, 0.08]]
      - [0.9, [0.0, 0.0, 0.0]]
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.3, [0.08, 0.0, 0.08]]
      - [0.6, [0.08, 0.0, 0.08]]
      - [0.9, [0.0, 0.0, 0.0]]
