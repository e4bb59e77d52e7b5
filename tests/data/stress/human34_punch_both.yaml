# Stress (human34): both hands thrown 25 cm forward in 0.3 s and back in 0.3 s, then
# alternating punches (left, right) of 20 cm, 0.2 s out and 0.2 s back.
name: human34_punch_both
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.3, [0.25, 0.0, 0.10]]
      - [0.6, [0.0, 0.0, 0.0]]
      - [1.0, [0.0, 0.0, 0.0]]
      - [1.2, [0.20, 0.0, 0.08]]
      - [1.4, [0.0, 0.0, 0.0]]
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.3, [0.25, 0.0, 0.10]]
      - [0.6, [0.0, 0.0, 0.0]]
      - [0.8, [0.20, 0.0, 0.08]]
      - [1.0, [0.0, 0.0, 0.0]]
