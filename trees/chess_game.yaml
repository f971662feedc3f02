name: chess_game
description: >
  A whole game of chess on the physical board, as perceive -> believe ->
  decide -> act. The chess perception plugin (chess.*) looks through the
  shoulder camera and writes beliefs to the blackboard: the board's pose
  (/beliefs/chess/board), the set learned from the initial position (colours
  and heights, /beliefs/chess/pieces), which squares hold a white or a black
  piece (/beliefs/chess/occupancy) and the opponent's move
  (/beliefs/chess/move). The chess player (chessplay.*) reads them, decides
  (the engine's reply, whether the board is as it should be) and acts (the
  arm's transfers, requests for help); it tells perception the game so far
  (/chess/position) and the placement it expects to see (/chess/expected).
  Every move is said aloud; the end (mate, stalemate, draws) is detected and
  the PGN written. Example (a simulated arm and opponent):
  groundling chess play --opponent simhuman
root:
  sequence:
    - do: chessplay.setup
      with: {robot_plays: white, engine: auto, skill: 5}
    - retry:
        do: chess.find_board
      times: 3
      name: find the board (a frame may come late)
    - retry:
        do: chess.pieces
      times: 3
      name: learn the set from the initial position
    - do: chessplay.start
    - selector:
        - repeat:
            sequence:
              - invert:
                  do: chessplay.game_over
              - selector:
                  - sequence:
                      - do: chessplay.robot_to_move
                      - do: chessplay.choose_reply
                      - selector:
                          - sequence:
                              - do: chessplay.execute
                              - do: chess.occupancy
                                with: {expected_key: /chess/expected, timeout_s: 8}
                                name: chess.occupancy (the move made)
                              - do: chessplay.verify
                            name: make the move and check it
                          - sequence:
                              - do: chessplay.grasp_failed
                              - do: chess.occupancy
                                with: {timeout_s: 10}
                                name: chess.occupancy (is the piece still there)
                              - do: chessplay.regrasp
                              - do: chess.occupancy
                                with: {expected_key: /chess/expected, timeout_s: 8}
                                name: chess.occupancy (the move made, again)
                              - do: chessplay.verify
                            name: grasp once more
                          - sequence:
                              - do: chessplay.look_again
                              - do: chess.occupancy
                                with: {expected_key: /chess/expected, timeout_s: 8}
                                name: chess.occupancy (after a piece was put right)
                              - do: chessplay.verify
                            name: look again after a correction
                          - sequence:
                              - do: chessplay.ask_for_help
                              - retry:
                                  sequence:
                                    - do: chess.occupancy
                                      with: {wait_for: expected, expected_key: /chess/expected, timeout_s: 10}
                                    - do: chessplay.board_restored
                                times: 30
                                name: until the board is put right
                            name: get help
                        memory: true
                        name: move the pieces, or get help
                      - do: chessplay.commit
                    name: the robot's move
                  - sequence:
                      - invert:
                          do: chessplay.robot_to_move
                      - do: chess.occupancy
                        with: {wait_for: change, expected_key: /chess/expected, timeout_s: 300}
                        name: chess.occupancy (the opponent moved)
                      - do: chess.moves
                      - selector:
                          - do: chessplay.take_opponent_move
                          - sequence:
                              - do: chessplay.correct_illegal
                              - retry:
                                  sequence:
                                    - do: chess.occupancy
                                      with: {wait_for: expected, expected_key: /chess/expected, timeout_s: 10}
                                    - do: chessplay.board_restored
                                times: 30
                                name: until the position is put back
                            name: have it put back
                        memory: true
                        name: a legal move, or put it back
                      - selector:
                          - do: chessplay.own_pieces_in_place
                          - sequence:
                              - do: chessplay.restore_own_pieces
                              - retry:
                                  sequence:
                                    - do: chess.occupancy
                                      with: {wait_for: expected, expected_key: /chess/expected, timeout_s: 10}
                                    - do: chessplay.board_restored
                                times: 30
                                name: until my pieces are back
                            name: ask for my pieces back
                          - succeed
                        memory: true
                        name: my pieces where they should be
                    name: the opponent's move
                memory: true
                name: one move
          times: -1
          name: move by move until the game ends
        - do: chessplay.finish
      memory: true
      name: play, then say how it ended
