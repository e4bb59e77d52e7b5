# OP3: right hand forward and a little up and in, over 1 s, both feet down, head kept level.
name: op3_reach
hold: 1.5
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [1.0, [0.06, 0.01, 0.02]]
  head_level:
    target: head
    kind: orientation
    weight: 0.5
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
