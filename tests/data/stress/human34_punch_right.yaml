# Stress (human34): a right punch, the hand thrown 25 cm forward in 0.15 s and pulled back in
# 0.15 s, twice.
name: human34_punch_right
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.15, [0.25, 0.0, 0.10]]
      - [0.3, [0.0, 0.0, 0.0]]
      - [0.5, [0.25, 0.0, 0.10]]
      - [0.65, [0.0, 0.0, 0.0]]
