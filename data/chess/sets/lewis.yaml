# After the Lewis chessmen: squat walrus-ivory figures, one side stained red
# as the originals were, on a stone-grey and slate-green board.
name: lewis
board:
  square_m: 0.055
  light_rgb: [208, 202, 186]
  dark_rgb: [92, 108, 94]
  border_m: 0.03
  frame_rgb: [70, 62, 54]
pieces:
  style: lewis
  white_rgb: [236, 226, 200]
  black_rgb: [142, 44, 36]
  scale: 1.05
