# human34: a fast punch — the right hand thrown 35 cm forward and back in 0.6 s, feet down.
# Without the consistency check the reaction moment puts the ZMP outside the support polygon;
# the consistent motion keeps it inside (the body moves as one piece to absorb it).
name: human34_fast_reach
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.3, [0.35, 0.0, 0.10]]
      - [0.6, [0.0, 0.0, 0.0]]
