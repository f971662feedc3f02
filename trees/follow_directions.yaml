name: follow_directions
description: >
  Follow English route directions: parse the instruction at /task/instruction
  into RCL through whichever parser plugin is installed (or take a ready
  program from /task/program), then run it on the navigator's robot, which
  sees only where it is and its neighbours and discovers the map as it goes.
  Example: groundling run follow_directions --set "/task/instruction=go left to the end of the hall"
blackboard:
  /task/map: cs_building
  /task/start: r201
  /task/heading: S
root:
  sequence:
    - selector:
        - check: /task/program
          exists: true
        - do: navigator.parse
          with: {text_key: /task/instruction, program_key: /task/program}
      name: get a program
    - say: "Following: {/task/program}"
    - do: navigator.follow
      with: {program_key: /task/program, map_key: /task/map, start_key: /task/start, heading_key: /task/heading, path_key: /task/path}
    - say: "Done. I went {/task/path}."
