name: demo
description: >
  A tour of the tree language, and the README's main job: the daemon runs it.
  It greets, calibrates through a subtree (retried, under a timeout), checks
  the result on the blackboard and reports.
blackboard:
  /demo/robot: gambit
  /demo/attempts: 0
root:
  sequence:
    - say: "Hello, I am {/demo/robot}. Starting the groundling demo."
    - parallel:
        - wait: 0.3
        - say: "Waiting a moment while my joints warm up."
      policy: all
      name: warm up
    - selector:
        - check: /demo/calibrated
          equals: true
        - timeout:
            retry:
              subtree: common/calibrate.yaml
            times: 3
          seconds: 10
      name: calibrate if needed
    - check: /demo/calibrated
      equals: true
    - invert:
        check: /demo/error
        exists: true
      name: no errors
    - say: "Calibrated. Demo complete."
