# Poppy Humanoid: a fast punch — the right hand thrown 15 cm forward (and 3 cm up) in 0.15 s and
# pulled back, twice, both feet down. Planned without the consistency check the arm's reaction
# puts the ZMP up to 47 mm outside the soles and in physics the feet slide 11 mm; the consistent
# motion moves the body against the arm (the pelvis turns and leans), keeps the ZMP on the soles
# and stands with the feet within 2 mm.
name: poppy_punch
hold: 1.0
tracks:
  right_hand:
    target: r_hand
    kind: position
    values: relative
    keyframes:
      - [0.0, [0.0, 0.0, 0.0]]
      - [0.15, [0.15, 0.0, 0.03]]
      - [0.3, [0.0, 0.0, 0.0]]
      - [0.45, [0.15, 0.0, 0.03]]
      - [0.6, [0.0, 0.0, 0.0]]
