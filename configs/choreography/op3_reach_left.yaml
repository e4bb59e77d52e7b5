# OP3: the left hand forward and down over 1 s (a pick from a low table), both feet down, head
# kept level.
name: op3_reach_left
hold: 1.5
tracks:
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [1.0, [0.06, 0.0, -0.03]]
  head_level:
    target: head
    kind: orientation
    weight: 0.5
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
