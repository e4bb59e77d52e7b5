# Stress (human34): the CoM thrown sideways to the outer edge of the left sole (13.5 cm) in
# 0.3 s, held, then to the right edge in 0.3 s and held.
name: human34_com_to_side
hold: 1.5
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.0, 0.135]]
      - [1.8, [0.0, 0.135]]
      - [2.1, [0.0, -0.135]]
