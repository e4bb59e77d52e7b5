# Stress (OP3): both hands thrown 15 cm forward in 0.15 s and back in 0.15 s, then alternating
# punches (left, right) 0.2 s out and 0.2 s back.
name: op3_punch_both
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.15, [0.15, 0.0, 0.03]]
      - [0.3, [0.0, 0.0, 0.0]]
      - [0.7, [0.0, 0.0, 0.0]]
      - [0.9, [0.15, 0.0, 0.03]]
      - [1.1, [0.0, 0.0, 0.0]]
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.15, [0.15, 0.0, 0.03]]
      - [0.3, [0.0, 0.0, 0.0]]
      - [0.5, [0.15, 0.0, 0.03]]
      - [0.7, [0.0, 0.0, 0.0]]
