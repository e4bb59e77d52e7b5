# Stress (OP3): the CoM thrown 4 cm beyond the soles' front edge in 0.3 s and held (issue 13,
# item 15: before the fallback this integrated an uncorrected tick with the ZMP 10 cm outside).
# An unreachable target: the track gives way, the ZMP never leaves the support polygon.
name: op3_com_past_toe
hold: 2.0
tracks:
  throw:
    kind: com_xy
    weight: 3.0
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0]]
      - [0.3, [0.111, 0.0]]
