# Poppy Humanoid, 8 s (issue 14's bring-up runs an 8 s choreography): the right hand reaches
# 8 cm forward, then the left, each held and brought back, both feet down, head kept level.
name: poppy_both_hands_8s
hold: 0.5
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [1.5, [0.08, 0.0, 0.02]]
      - [2.5, [0.08, 0.0, 0.02]]
      - [4.0, [0.0, 0.0, 0.0]]
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [4.0, [0.0, 0.0, 0.0]]
      - [5.5, [0.08, 0.0, 0.02]]
      - [6.5, [0.08, 0.0, 0.02]]
      - [7.5, [0.0, 0.0, 0.0]]
  head_level:
    target: head
    kind: orientation
    weight: 0.5
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
