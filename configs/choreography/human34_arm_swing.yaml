# human34: both arms swung forward and up, fast (0.5 s), and back down, feet down.
# The CoM track holds the centre of mass, so the kinematic-only motion leaves the reaction of the
# arms' angular momentum to the feet: it pushes the ZMP past the heels. The consistent motion
# shifts the CoM against it (the ankle strategy) and keeps the ZMP inside.
name: human34_arm_swing
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.5, [0.30, 0.0, 0.30]]
      - [1.0, [0.30, 0.0, 0.30]]
      - [1.5, [0.0, 0.0, 0.0]]
  left_hand:
    target: l_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.5, [0.30, 0.0, 0.30]]
      - [1.0, [0.30, 0.0, 0.30]]
      - [1.5, [0.0, 0.0, 0.0]]
