# A modern stylised set: ball-topped pieces in white and black on a
# pale grey and steel-blue board with 45 mm squares.
name: ball
board:
  square_m: 0.045
  light_rgb: [222, 226, 230]
  dark_rgb: [72, 98, 134]
  border_m: 0.02
  frame_rgb: [48, 52, 60]
pieces:
  style: ball
  white_rgb: [246, 242, 232]
  black_rgb: [32, 32, 36]
  scale: 0.9
