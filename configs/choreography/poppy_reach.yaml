# Poppy Humanoid: the right hand reaches 10 cm forward and a little up over 2 s (a hand held out
# to take something), holds, and comes back, both feet down, head kept level.
name: poppy_reach
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [2.0, [0.10, 0.0, 0.02]]
      - [3.5, [0.10, 0.0, 0.02]]
      - [5.5, [0.0, 0.0, 0.0]]
  head_level:
    target: head
    kind: orientation
    weight: 0.5
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
