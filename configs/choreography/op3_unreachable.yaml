# OP3: the right hand pulled 40 cm forward — far outside the workspace. The solver must degrade
# smoothly (bounded accelerations, no NaN) and never tip the balance.
name: op3_unreachable
hold: 2.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [1.0, [0.40, 0.0, 0.0]]
