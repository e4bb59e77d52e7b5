# Stress (OP3): a right punch, the hand thrown 20 cm forward in 0.2 s and pulled back in 0.2 s,
# twice (the arm cannot reach that far: the track gives way at full stretch).
name: op3_punch_right
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.2, [0.20, 0.0, 0.05]]
      - [0.4, [0.0, 0.0, 0.0]]
      - [0.6, [0.20, 0.0, 0.05]]
      - [0.8, [0.0, 0.0, 0.0]]
