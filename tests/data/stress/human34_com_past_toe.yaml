# Stress (human34): the CoM thrown 4 cm beyond the soles' front edge in 0.3 s and held.
name: human34_com_past_toe
hold: 2.0
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.232, 0.0]]
