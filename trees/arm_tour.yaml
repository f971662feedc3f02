name: arm_tour
description: >
  Exercise the simulated arm through its tree behaviours: home, a Cartesian
  move, an approach and retreat along the gripper's axis, the gripper, and
  back. Needs `groundling arm` running (the README's `make demo` starts it).
root:
  sequence:
    - say: "Moving to the ready pose."
    - timeout:
        do: arm.home
      seconds: 30
    - say: "Reaching over the table."
    - do: arm.move_to
      with: {position: [0.5, 0.0, 0.25], yaw: 0.0}
    - do: arm.release
    - do: arm.approach
      with: {position: [0.5, 0.0, 0.10], distance: 0.10}
    - selector:
        - do: arm.grip
          name: grip (nothing there)
        - say: "Nothing between my jaws, as expected."
    - do: arm.retreat
      with: {distance: 0.10}
    - do: arm.release
    - do: arm.home
    - say: "Tour complete."
