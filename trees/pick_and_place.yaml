name: pick_and_place
description: >
  Put the objects a person describes in the bin: look at the table (objects
  segmented above its plane, colour and shape believed from the camera),
  parse the description at /task/text and choose the set of objects it most
  probably means (the joint model's P(G | x, O)), then move them one by one
  with top grasps and look again to check. A description naming nothing on
  the table is answered in words and nothing moves. Example (a simulated arm
  and a scene): groundling tabletop run --scene data/tabletop/scenes/example1.json --say "put the red cubes in the bin"
blackboard:
  /task/text: put the red cubes in the bin
root:
  sequence:
    - do: pickplace.look
    - do: pickplace.understand
      with: {text_key: /task/text, selected_key: /task/selected}
    - selector:
        - repeat:
            sequence:
              - do: pickplace.has_next
              - do: pickplace.put_next
            name: one object
          times: -1
        - succeed
      name: every chosen object
    - do: pickplace.check
  memory: true
  name: look, understand, move, check
