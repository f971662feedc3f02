# A tournament set: boxwood and ebonised Staunton pieces (king 95 mm) on a
# maple and walnut board with 50 mm squares.
name: staunton
board:
  square_m: 0.05
  light_rgb: [234, 214, 176]
  dark_rgb: [146, 96, 60]
  border_m: 0.025
  frame_rgb: [92, 58, 36]
pieces:
  style: staunton
  white_rgb: [228, 204, 158]
  black_rgb: [44, 34, 30]
  scale: 1.0
