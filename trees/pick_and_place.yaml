name: pick_and_place
description: >
  Put the objects a person describes in the bin. Perceive: the table seen
  through the shoulder camera (tabletop.segment: objects above the table's
  plane, the bin), believe: each object's colour and shape as distributions
  (tabletop.attributes), both written to /beliefs/objects; decide: the
  description at /task/text parsed and grounded, the set of objects it most
  probably means (P(G | x, O)) written to /task/selected (pickplace.select);
  act: each chosen object looked at closer from the palm camera
  (pickplace.look_closer moves, tabletop.top_view reads the view) and put in
  the bin with a top grasp (pickplace.put_next); then look again and check.
  A description naming nothing on the table is answered in words and
  nothing moves. Example, on a simulated arm with a shipped scene:
  groundling tabletop run --scene data/tabletop/scenes/four_blocks.json --say "put the red cube and the blue ball in the bin"
blackboard:
  /task/text: put the red cubes in the bin
root:
  sequence:
    - do: pickplace.clear_view            # act: the arm out of the camera's view
    - do: tabletop.segment                # perceive: a shoulder frame -> the objects and the bin
      with: {camera: shoulder, objects_key: /beliefs/objects}
    - do: tabletop.attributes             # believe: P(colour), P(shape) of each object
      with: {objects_key: /beliefs/objects}
    - do: pickplace.select                # decide: the set the description most probably means
      with: {text_key: /task/text, objects_key: /beliefs/objects, selected_key: /task/selected}
    - selector:
        - repeat:
            sequence:
              - do: pickplace.has_next
                with: {selected_key: /task/selected, target_key: /task/target}
              - retry:
                  sequence:
                    - do: pickplace.look_closer     # act: the palm camera above it
                    - do: tabletop.top_view         # perceive: its footprint from above
                    - do: pickplace.look_closer     # again from straight above, when found off centre
                      with: {again: true}
                    - do: tabletop.top_view
                    - do: pickplace.put_next        # act: grasp, carry, let go over the bin
                  memory: true
                  name: closer look and grasp
                times: 2
            memory: true
            name: one object
          times: -1
        - succeed
      name: act on every chosen object
    - do: pickplace.clear_view            # look again ...
    - do: tabletop.segment
      with: {camera: shoulder, objects_key: /beliefs/objects}
    - do: tabletop.attributes
      with: {objects_key: /beliefs/objects}
    - do: pickplace.check                 # ... and check: the chosen gone, the others still there
      with: {objects_key: /beliefs/objects}
  memory: true
  name: perceive, believe, decide, act, check
