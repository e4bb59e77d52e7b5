# The paper's Fig. 1 mirrored: both feet down, the left hand driven forward and slightly down.
# The figure has to shift its weight to keep the ZMP inside while the hand follows.
name: human34_reach_left
hold: 1.5
tracks:
  left_hand:
    target: l_hand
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
