# human34: the right hand pulled 1 m forward over 3 s — far outside the workspace. The solver must degrade
# smoothly (bounded accelerations, no NaN) and never tip the balance.
name: human34_unreachable
hold: 1.5
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [3.0, [1.0, 0.0, 0.0]]
