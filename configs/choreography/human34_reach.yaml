# The paper's Fig. 1: both feet down, the right hand driven forward and slightly down.
# The figure has to shift its weight to keep the ZMP inside while the hand follows.
name: human34_reach
hold: 1.5
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative          # offsets from where the hand starts [m]
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [1.5, [0.30, 0.0, -0.05]]
  head_level:
    target: head_top
    kind: orientation
    weight: 0.5
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
