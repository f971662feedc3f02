name: calibrate
description: A pretend calibration used by the demo; shows a reusable subtree.
root:
  sequence:
    - say: "Calibrating."
    - wait: 0.2
    - set: /demo/calibrated
      value: true
